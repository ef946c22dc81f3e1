#include "aptk/algorithms/brdf_fit.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "aptk/algorithms/nnls.h"
#include "brdf_fit_common.h"
#include "ceres_log.h"
#include "aptk/core/error.h"
#include "aptk/core/frame.h"
#include "aptk/core/rng.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

std::string_view to_string(FitLoss l) noexcept {
  switch (l) {
    case FitLoss::Squared: return "squared";
    case FitLoss::Huber: return "huber";
    case FitLoss::Cauchy: return "cauchy";
    case FitLoss::SoftLOne: return "soft-l1";
  }
  return "?";
}

FitLoss parse_fit_loss(std::string_view s) {
  for (FitLoss l : {FitLoss::Squared, FitLoss::Huber, FitLoss::Cauchy, FitLoss::SoftLOne})
    if (to_string(l) == s) return l;
  throw InputError(concat("loss '", s, "' is unknown; expected squared, huber, cauchy or soft-l1"));
}

std::string_view to_string(FitSpace s) noexcept { return s == FitSpace::Log ? "log" : "linear"; }

FitSpace parse_fit_space(std::string_view s) {
  for (FitSpace f : {FitSpace::Linear, FitSpace::Log})
    if (to_string(f) == s) return f;
  throw InputError(concat("fit space '", s, "' is unknown; expected linear or log"));
}

std::string_view to_string(FitSolver s) noexcept { return s == FitSolver::Ceres ? "ceres" : "batched"; }

FitSolver parse_fit_solver(std::string_view s) {
  for (FitSolver f : {FitSolver::Batched, FitSolver::Ceres})
    if (to_string(f) == s) return f;
  throw InputError(concat("fit solver '", s, "' is unknown; expected batched or ceres"));
}

void BrdfSamples::validate(std::string_view what) const {
  if (wo.cols() != wi.cols() || values.cols() != wi.cols())
    throw InputError(concat(what, ": ", wi.cols(), " incident directions, ", wo.cols(), " outgoing directions and ",
                            values.cols(), " values; expected equal counts"));
  if (weights.size() != 0 && weights.size() != wi.cols())
    throw InputError(concat(what, ": ", weights.size(), " weights for ", wi.cols(), " samples"));
  for (Index s = 0; s < wi.cols(); ++s) {
    require_unit(wi.col(s), concat(what, ": sample ", s, " incident"), 1e-6);
    require_unit(wo.col(s), concat(what, ": sample ", s, " outgoing"), 1e-6);
    require_upper_hemisphere(wi.col(s), concat(what, ": sample ", s, " incident"), 1e-9);
    require_upper_hemisphere(wo.col(s), concat(what, ": sample ", s, " outgoing"), 1e-9);
    if (!values.col(s).allFinite())
      throw InputError(concat(what, ": sample ", s, " has a non-finite value"));
    if (weights.size() && !(weights(s) >= 0))
      throw InputError(concat(what, ": sample ", s, " has weight ", weights(s), ", expected >= 0"));
  }
}

void BrdfFitOptions::validate(const BrdfSamples& samples) const {
  if (model.terms().empty()) throw InputError("BrdfFitOptions::model is empty");
  if (starts < 1) throw InputError(concat("BrdfFitOptions::starts = ", starts, ": must be >= 1"));
  if (max_iterations < 1) throw InputError(concat("BrdfFitOptions::max_iterations = ", max_iterations, ": must be >= 1"));
  if (grid < 1) throw InputError(concat("BrdfFitOptions::grid = ", grid, ": must be >= 1"));
  if (!(loss_scale > 0)) throw InputError(concat("BrdfFitOptions::loss_scale = ", loss_scale, ": must be > 0"));
  if (!initial.empty()) model.validate(initial);
  const Index residuals = 3 * samples.size();
  if (residuals < model.parameter_count())
    throw InputError(concat("too few samples to fit '", model.spec(), "': ", samples.size(), " samples x 3 channels = ",
                            residuals, " residuals for ", model.parameter_count(), " parameters"));
}

OptionValues BrdfFitOptions::describe() const {
  return {{"model", model.spec()},
          {"starts", std::to_string(starts)},
          {"loss", std::string(to_string(loss))},
          {"loss_scale", concat(loss_scale)},
          {"space", std::string(to_string(space))},
          {"max_iterations", std::to_string(max_iterations)},
          {"seed", std::to_string(seed)}};
}

namespace detail {

std::vector<double> FitTransform::to_internal(const std::vector<double>& p) const {
  std::vector<double> q(p);
  for (std::size_t i = 0; i < p.size(); ++i)
    if (info[i].log_scale) q[i] = std::log(p[i]);
  return q;
}

std::vector<double> FitTransform::to_model(const std::vector<double>& q) const {
  std::vector<double> p(q);
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (info[i].log_scale) p[i] = std::exp(q[i]);
    p[i] = std::clamp(p[i], info[i].lower, info[i].upper);
  }
  return p;
}

double FitTransform::lower(std::size_t i) const { return info[i].log_scale ? std::log(info[i].lower) : info[i].lower; }
double FitTransform::upper(std::size_t i) const { return info[i].log_scale ? std::log(info[i].upper) : info[i].upper; }

double linear_rms(const BrdfModel& model, const std::vector<double>& p, const BrdfSamples& samples) {
  double s2 = 0;
  for (Index s = 0; s < samples.size(); ++s) {
    double rgb[3];
    model.eval(p.data(), samples.wi.col(s).data(), samples.wo.col(s).data(), rgb);
    for (int c = 0; c < 3; ++c) s2 += (rgb[c] - samples.values(c, s)) * (rgb[c] - samples.values(c, s));
  }
  return samples.size() ? std::sqrt(s2 / (3.0 * double(samples.size()))) : 0.0;
}

std::string bound_limited(const std::vector<ParameterInfo>& info, const std::vector<double>& params) {
  std::string at_bound;
  for (std::size_t i = 0; i < info.size(); ++i) {
    const ParameterInfo& pi = info[i];
    if (pi.colour) continue;
    const double v = params[i], lo = pi.lower, hi = pi.upper;
    const double tol = 1e-6 * std::max({1.0, std::fabs(lo), std::fabs(hi)});
    const bool low = std::isfinite(lo) && (pi.log_scale ? v <= lo * (1 + 1e-6) : v - lo <= tol);
    const bool high = std::isfinite(hi) && (pi.log_scale ? v >= hi * (1 - 1e-6) : hi - v <= tol);
    if (low || high)
      at_bound += concat(at_bound.empty() ? "" : ", ", pi.name, " = ", v, " at its ", low ? "lower" : "upper", " bound");
  }
  return at_bound;
}

void note_bound_limited(const std::vector<ParameterInfo>& info, const std::vector<double>& params, Summary& s) {
  const std::string at_bound = bound_limited(info, params);
  if (at_bound.empty()) return;
  if (s.status == Status::Success) s.status = Status::NoConvergence;
  s.message += "; bound-limited: " + at_bound;
}

}  // namespace detail

namespace {

using detail::FitTransform;
using detail::linear_rms;

/// Residuals of samples [first, first + count): 3 per sample.
struct ModelResidual {
  const BrdfModel* model;
  const FitTransform* transform;
  const BrdfSamples* samples;
  FitSpace space = FitSpace::Linear;
  Index first = 0;
  Index count = -1;  // -1: all samples

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using std::exp;
    const std::size_t P = transform->info.size();
    T local[64];  // on the stack for every model but the largest
    std::vector<T> heap(P > 64 ? P : 0);
    T* const p = P > 64 ? heap.data() : local;
    for (std::size_t i = 0; i < P; ++i) p[i] = transform->info[i].log_scale ? exp(parameters[0][i]) : parameters[0][i];
    const Index end = count < 0 ? samples->size() : first + count;
    for (Index s = first; s < end; ++s) {
      const T wi[3] = {T(samples->wi(0, s)), T(samples->wi(1, s)), T(samples->wi(2, s))};
      const T wo[3] = {T(samples->wo(0, s)), T(samples->wo(1, s)), T(samples->wo(2, s))};
      T rgb[3];
      model->eval(p, wi, wo, rgb);
      const double w = samples->weights.size() ? std::sqrt(samples->weights(s)) : 1.0;
      if (space == FitSpace::Log) {
        using std::log1p;
        const double ci = samples->wi(2, s);
        for (int c = 0; c < 3; ++c)
          residuals[3 * (s - first) + c] =
              w * (log1p(ci * rgb[c]) - std::log1p(ci * std::max(0.0, samples->values(c, s))));
      } else {
        for (int c = 0; c < 3; ++c) residuals[3 * (s - first) + c] = w * (rgb[c] - samples->values(c, s));
      }
    }
    return true;
  }
};

ceres::LossFunction* make_loss(FitLoss l, double s) {
  switch (l) {
    case FitLoss::Squared: return nullptr;
    case FitLoss::Huber: return new ceres::HuberLoss(s);
    case FitLoss::Cauchy: return new ceres::CauchyLoss(s);
    case FitLoss::SoftLOne: return new ceres::SoftLOneLoss(s);
  }
  return nullptr;
}

using detail::quiet_ceres;

BrdfFit solve_from(const BrdfModel& model, const FitTransform& tr, const BrdfSamples& samples,
                   const BrdfFitOptions& o, const std::vector<double>& start) {
  quiet_ceres();
  std::vector<double> q = tr.to_internal(start);
  const int P = model.parameter_count();
  ceres::Problem problem;
  if (o.loss == FitLoss::Squared) {
    // One block for all samples: the same cost, far less bookkeeping.
    auto* cost = new ceres::DynamicAutoDiffCostFunction<ModelResidual, 8>(new ModelResidual{&model, &tr, &samples, o.space});
    cost->AddParameterBlock(P);
    cost->SetNumResiduals(int(3 * samples.size()));
    problem.AddResidualBlock(cost, nullptr, q.data());
  } else {
    // A robust loss acts on each sample's residual, so every sample is its own block.
    for (Index s = 0; s < samples.size(); ++s) {
      auto* cost =
          new ceres::DynamicAutoDiffCostFunction<ModelResidual, 8>(new ModelResidual{&model, &tr, &samples, o.space, s, 1});
      cost->AddParameterBlock(P);
      cost->SetNumResiduals(3);
      problem.AddResidualBlock(cost, make_loss(o.loss, o.loss_scale), q.data());
    }
  }
  for (int i = 0; i < P; ++i) {
    const double lo = tr.lower(std::size_t(i)), hi = tr.upper(std::size_t(i));
    if (std::isfinite(lo)) problem.SetParameterLowerBound(q.data(), i, lo);
    if (std::isfinite(hi)) problem.SetParameterUpperBound(q.data(), i, hi);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = o.function_tolerance;
  so.gradient_tolerance = o.gradient_tolerance;
  so.parameter_tolerance = o.parameter_tolerance;
  so.num_threads = 1;  // callers parallelize over fits
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  std::string log;
  {
    const detail::CeresLogCapture capture(&log);
    ceres::Solve(so, &problem, &summary);
  }
  BrdfFit fit;
  fit.model = model;
  fit.params = tr.to_model(q);
  fit.cost = summary.final_cost;
  fit.rms = linear_rms(model, fit.params, samples);
  Summary& s = fit.summary;
  s.method = "fit-" + model.spec();
  s.iterations = int(summary.iterations.size()) - 1;
  s.message = summary.message;
  s.total_seconds = summary.total_time_in_seconds;
  switch (summary.termination_type) {
    case ceres::CONVERGENCE:
    case ceres::USER_SUCCESS: s.status = Status::Success; break;
    case ceres::NO_CONVERGENCE: s.status = Status::NoConvergence; break;
    default: s.status = Status::NumericalIssue; break;
  }
  if (!std::isfinite(fit.cost)) s.status = Status::NumericalIssue;
  if (!log.empty()) s.message += "; " + log;
  // A shape parameter that ends on its bound is where the range stopped the fit, not where the
  // data put it: usable, but not a free optimum, and said so.
  detail::note_bound_limited(tr.info, fit.params, s);
  return fit;
}

}  // namespace

Eigen::MatrixXd parameter_covariance(const BrdfModel& model, const std::vector<double>& params,
                                     const BrdfSamples& samples, double sigma2, FitSpace space) {
  FitTransform tr{model.parameters()};
  const std::vector<double> q = tr.to_internal(params);
  const int P = model.parameter_count();
  const int R = int(3 * samples.size());
  ceres::DynamicAutoDiffCostFunction<ModelResidual, 8> cost(new ModelResidual{&model, &tr, &samples, space});
  cost.AddParameterBlock(P);
  cost.SetNumResiduals(R);
  std::vector<double> residuals(static_cast<std::size_t>(R)), jac(static_cast<std::size_t>(R) * P);
  const double* blocks[] = {q.data()};
  double* jacobians[] = {jac.data()};
  cost.Evaluate(blocks, residuals.data(), jacobians);
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(jac.data(), R, P);
  Eigen::MatrixXd JtJ = J.transpose() * J;
  // Damped inverse: directions the data do not determine get a bounded variance.
  JtJ.diagonal().array() += 1e-9 * std::max(1e-300, JtJ.diagonal().maxCoeff());
  return sigma2 * JtJ.ldlt().solve(Eigen::MatrixXd::Identity(P, P));
}

std::vector<double> to_internal_parameters(const BrdfModel& model, const std::vector<double>& params) {
  return FitTransform{model.parameters()}.to_internal(params);
}

std::vector<double> from_internal_parameters(const BrdfModel& model, const std::vector<double>& internal) {
  return FitTransform{model.parameters()}.to_model(internal);
}

double fit_colours(const BrdfModel& model, std::vector<double>& params, const BrdfSamples& samples) {
  const auto info = model.parameters();
  // Each term's shape: the model with that term's colour set to 1 and the others to 0.
  std::vector<std::size_t> colour_start;
  {
    std::size_t offset = 0;
    for (BrdfTerm t : model.terms()) {
      colour_start.push_back(offset);
      offset += std::size_t(parameter_count(t));
    }
  }
  const Index S = samples.size(), T = Index(colour_start.size());
  Eigen::MatrixXd A(S, T);
  std::vector<double> p = params;
  for (Index t = 0; t < T; ++t) {
    for (Index u = 0; u < T; ++u)
      for (int c = 0; c < 3; ++c) p[colour_start[std::size_t(u)] + std::size_t(c)] = (u == t) ? 1.0 : 0.0;
    for (Index s = 0; s < S; ++s) {
      double rgb[3];
      model.eval(p.data(), samples.wi.col(s).data(), samples.wo.col(s).data(), rgb);
      A(s, t) = rgb[0];
    }
  }
  Eigen::VectorXd w = samples.weights.size() ? Eigen::VectorXd(samples.weights.cwiseSqrt()) : Eigen::VectorXd::Ones(S);
  const Eigen::MatrixXd Aw = w.asDiagonal() * A;
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd b = w.asDiagonal() * samples.values.row(c).transpose();
    const Eigen::VectorXd x = nnls(Aw, b).x;
    for (Index t = 0; t < T; ++t) {
      const std::size_t i = colour_start[std::size_t(t)] + std::size_t(c);
      params[i] = std::clamp(x(t), info[i].lower, info[i].upper);
    }
  }
  return linear_rms(model, params, samples);
}

BrdfFit fit_brdf(const BrdfSamples& samples, const BrdfFitOptions& o) {
  samples.validate("BRDF samples");
  o.validate(samples);
  FitTransform tr{o.model.parameters()};
  std::vector<double> first = o.initial;
  if (first.empty()) {
    first = o.model.typical_parameters();
    fit_colours(o.model, first, samples);
  }
  BrdfFit best;
  best.cost = std::numeric_limits<double>::infinity();
  for (int s = 0; s < o.starts; ++s) {
    std::vector<double> start = first;
    if (s > 0) {
      Rng rng(o.seed, std::uint64_t(s));
      for (std::size_t i = 0; i < start.size(); ++i) {
        const ParameterInfo& pi = tr.info[i];
        if (pi.colour) continue;
        if (pi.log_scale)
          start[i] = std::clamp(start[i] * std::pow(10.0, rng.uniform(-1, 1)), pi.lower, pi.upper);
        else if (std::isfinite(pi.lower) && std::isfinite(pi.upper))  // within 4 of typical: ranges can be wide
          start[i] = rng.uniform(std::max(pi.lower, pi.typical - 4), std::min(pi.upper, pi.typical + 4));
        else
          start[i] += rng.uniform(-1, 1) * std::max(1.0, std::fabs(start[i]));
      }
      fit_colours(o.model, start, samples);
    }
    BrdfFit f = solve_from(o.model, tr, samples, o, start);
    if (f.cost < best.cost || s == 0) best = std::move(f);
  }
  best.summary.options = o.describe();
  return best;
}

}  // namespace aptk
