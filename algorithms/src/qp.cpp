#include "aptk/algorithms/qp.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <cmath>
#include <limits>

#include "aptk/core/error.h"

namespace aptk {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void QpConstraints::stacked(Index n, MatrixXd& G, VectorXd& h, std::vector<std::string>& labels) const {
  std::vector<std::pair<VectorXd, double>> rows;
  labels.clear();
  for (Index i = 0; i < A.rows(); ++i) {
    rows.push_back({A.row(i).transpose(), b(i)});
    labels.push_back(i < Index(names.size()) ? names[std::size_t(i)] : "inequality " + std::to_string(i));
  }
  for (Index k = 0; k < lower.size(); ++k)
    if (std::isfinite(lower(k))) {
      rows.push_back({-VectorXd::Unit(n, k), -lower(k)});
      labels.push_back("x" + std::to_string(k) + " >= " + std::to_string(lower(k)));
    }
  for (Index k = 0; k < upper.size(); ++k)
    if (std::isfinite(upper(k))) {
      rows.push_back({VectorXd::Unit(n, k), upper(k)});
      labels.push_back("x" + std::to_string(k) + " <= " + std::to_string(upper(k)));
    }
  G.resize(Index(rows.size()), n);
  h.resize(Index(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    G.row(Index(i)) = rows[i].first.transpose();
    h(Index(i)) = rows[i].second;
  }
}

QpResult solve_qp(const MatrixXd& Qin, const VectorXd& qin, const QpConstraints& c) {
  const Index n = qin.size();
  APTK_CHECK(Qin.rows() == n && Qin.cols() == n);
  QpResult res;
  MatrixXd G;
  VectorXd h;
  std::vector<std::string> labels;
  c.stacked(n, G, h, labels);

  // Eliminate equalities: x = x0 + Z y with E x0 = f and E Z = 0.
  VectorXd x0 = VectorXd::Zero(n);
  MatrixXd Z = MatrixXd::Identity(n, n);
  if (c.E.rows() > 0) {
    Eigen::ColPivHouseholderQR<MatrixXd> qr(c.E.transpose());  // E^T = Q R P^T
    const Index rank = qr.rank();
    x0 = c.E.completeOrthogonalDecomposition().solve(c.f);
    if ((c.E * x0 - c.f).norm() > 1e-9 * (1 + c.f.norm())) {
      res.summary.status = Status::Infeasible;
      res.summary.message = "the equality constraints are inconsistent";
      res.x = x0;
      return res;
    }
    const MatrixXd Qfull = qr.householderQ() * MatrixXd::Identity(n, n);
    Z = Qfull.rightCols(n - rank);
  }
  const Index m = Z.cols();
  MatrixXd Q = Z.transpose() * Qin * Z;
  const double ridge = 1e-12 * std::max(1e-300, Q.diagonal().cwiseAbs().mean());
  Q.diagonal().array() += ridge;
  const VectorXd q = Z.transpose() * (qin - Qin * x0);
  const MatrixXd Gy = G * Z;
  const VectorXd hy = h - G * x0;

  if (m == 0) {  // the equalities fix x
    res.x = x0;
    for (Index i = 0; i < G.rows(); ++i)
      if (G.row(i).dot(x0) > h(i) + 1e-9 * (1 + std::fabs(h(i)))) {
        res.summary.status = Status::Infeasible;
        res.summary.message = labels[std::size_t(i)];
      }
    res.multipliers = VectorXd::Zero(G.rows());
    return res;
  }
  Eigen::LLT<MatrixXd> llt(Q);
  if (llt.info() != Eigen::Success) {
    res.summary.status = Status::NumericalIssue;
    res.summary.message = "the Hessian is not positive semi-definite";
    res.x = x0;
    res.multipliers = VectorXd::Zero(G.rows());
    return res;
  }
  const MatrixXd L = llt.matrixL();
  const MatrixXd Linv = L.triangularView<Eigen::Lower>().solve(MatrixXd::Identity(m, m));

  VectorXd y = llt.solve(q);
  std::vector<Index> active;
  VectorXd u;  // multipliers of `active`
  const double scale = std::max({1.0, q.cwiseAbs().maxCoeff(), Q.cwiseAbs().maxCoeff()});
  const int max_iter = int(10 * (Gy.rows() + m)) + 50;

  for (; res.summary.iterations < max_iter; ++res.summary.iterations) {
    // Most violated constraint.
    Index p = -1;
    double worst = 0;
    for (Index i = 0; i < Gy.rows(); ++i) {
      if (std::find(active.begin(), active.end(), i) != active.end()) continue;
      const double s = Gy.row(i).dot(y) - hy(i);
      const double rel = s / (1.0 + Gy.row(i).norm() * (1.0 + y.norm()));
      if (s > 0 && rel > 1e-13 && s > worst) {
        worst = s;
        p = i;
      }
    }
    if (p < 0) break;  // primal feasible: optimal
    double up = 0;     // multiplier of p during its insertion
    while (true) {
      const VectorXd ap = Gy.row(p).transpose();
      VectorXd z, r;
      if (active.empty()) {
        z = Linv.transpose() * (Linv * ap);
      } else {
        MatrixXd N(m, Index(active.size()));
        for (std::size_t j = 0; j < active.size(); ++j) N.col(Index(j)) = Gy.row(active[j]).transpose();
        const MatrixXd B = Linv * N;
        Eigen::HouseholderQR<MatrixXd> qr(B);
        const Index k = Index(active.size());
        const MatrixXd Qf = qr.householderQ() * MatrixXd::Identity(m, m);
        const MatrixXd R = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
        const MatrixXd J1 = Linv.transpose() * Qf.leftCols(k), J2 = Linv.transpose() * Qf.rightCols(m - k);
        z = J2 * (J2.transpose() * ap);
        r = R.triangularView<Eigen::Upper>().solve(VectorXd(J1.transpose() * ap));
      }
      // Dual step limit: the first active multiplier to reach zero.
      double t1 = std::numeric_limits<double>::infinity();
      Index drop = -1;
      for (Index j = 0; j < r.size(); ++j)
        if (r(j) > 1e-14 && u(j) / r(j) < t1) {
          t1 = u(j) / r(j);
          drop = j;
        }
      const double az = ap.dot(z);
      const double t2 = az > 1e-14 * ap.squaredNorm() / scale ? (Gy.row(p).dot(y) - hy(p)) / az
                                                               : std::numeric_limits<double>::infinity();
      if (!std::isfinite(t1) && !std::isfinite(t2)) {
        res.summary.status = Status::Infeasible;
        res.summary.message = labels[std::size_t(p)];
        std::string with;
        for (Index j : active) with += (with.empty() ? "" : ", ") + labels[std::size_t(j)];
        if (!with.empty()) res.summary.message += " (conflicts with " + with + ")";
        res.x = x0 + Z * y;
        res.multipliers = VectorXd::Zero(G.rows());
        return res;
      }
      const double t = std::min(t1, t2);
      y -= t * z;
      if (r.size()) u -= t * r;
      up += t;
      if (t2 <= t1) {  // p joins the active set
        active.push_back(p);
        u.conservativeResize(u.size() + 1);
        u(u.size() - 1) = up;
        break;
      }
      // Drop the blocking constraint and continue the step for p.
      active.erase(active.begin() + drop);
      VectorXd nu(u.size() - 1);
      for (Index j = 0, k2 = 0; j < u.size(); ++j)
        if (j != drop) nu(k2++) = u(j);
      u = nu;
    }
  }
  res.x = x0 + Z * y;
  res.multipliers = VectorXd::Zero(G.rows());
  for (std::size_t j = 0; j < active.size(); ++j) res.multipliers(active[j]) = std::max(0.0, u(Index(j)));
  if (c.E.rows() > 0) {  // equality multipliers from stationarity: E^T nu = q - Q x - G^T u
    const VectorXd g = qin - Qin * res.x - G.transpose() * res.multipliers;
    res.equality_multipliers = c.E.transpose().completeOrthogonalDecomposition().solve(g);
  }
  return res;
}

double kkt_residual(const MatrixXd& Q, const VectorXd& q, const QpConstraints& c, const QpResult& r) {
  MatrixXd G;
  VectorXd h;
  std::vector<std::string> labels;
  c.stacked(q.size(), G, h, labels);
  VectorXd grad = Q * r.x - q + G.transpose() * r.multipliers;
  if (c.E.rows() > 0) grad += c.E.transpose() * r.equality_multipliers;
  const double scale = 1.0 + q.norm() + Q.norm() * r.x.norm();
  double worst = grad.norm() / scale;
  for (Index i = 0; i < G.rows(); ++i) {
    const double s = G.row(i).dot(r.x) - h(i);
    worst = std::max(worst, std::max(0.0, s) / (1 + std::fabs(h(i))));           // primal
    worst = std::max(worst, std::max(0.0, -r.multipliers(i)));                    // dual
    worst = std::max(worst, std::fabs(s * r.multipliers(i)) / scale);             // complementarity
  }
  if (c.E.rows() > 0) worst = std::max(worst, (c.E * r.x - c.f).norm() / (1 + c.f.norm()));
  return worst;
}

}  // namespace aptk
