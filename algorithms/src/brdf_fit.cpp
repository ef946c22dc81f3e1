#include "aptk/algorithms/brdf_fit.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "aptk/algorithms/nnls.h"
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

void svbrdf_sample_directions(const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views, Eigen::Matrix3Xd& wi,
                              Eigen::Matrix3Xd& wo) {
  wi.resize(3, lights.cols() * views.cols());
  wo.resize(3, lights.cols() * views.cols());
  for (Index l = 0; l < lights.cols(); ++l)
    for (Index v = 0; v < views.cols(); ++v) {
      wi.col(l * views.cols() + v) = lights.col(l);
      wo.col(l * views.cols() + v) = views.col(v);
    }
}

namespace {

/// Internal parameters: log of the log_scale ones, the others as they are.
struct Transform {
  std::vector<ParameterInfo> info;
  std::vector<double> to_internal(const std::vector<double>& p) const {
    std::vector<double> q(p);
    for (std::size_t i = 0; i < p.size(); ++i)
      if (info[i].log_scale) q[i] = std::log(p[i]);
    return q;
  }
  std::vector<double> to_model(const std::vector<double>& q) const {
    std::vector<double> p(q);
    // exp(log(bound)) can land an ulp outside the bound: the ranges are inclusive.
    for (std::size_t i = 0; i < q.size(); ++i) {
      if (info[i].log_scale) p[i] = std::exp(q[i]);
      p[i] = std::clamp(p[i], info[i].lower, info[i].upper);
    }
    return p;
  }
};

/// Residuals of samples [first, first + count): 3 per sample.
struct ModelResidual {
  const BrdfModel* model;
  const Transform* transform;
  const BrdfSamples* samples;
  FitSpace space = FitSpace::Linear;
  Index first = 0;
  Index count = -1;  // -1: all samples

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using std::exp;
    const std::size_t P = transform->info.size();
    T p[64];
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

double rms_of(const BrdfModel& model, const std::vector<double>& p, const BrdfSamples& samples) {
  double s2 = 0;
  for (Index s = 0; s < samples.size(); ++s) {
    double rgb[3];
    model.eval(p.data(), samples.wi.col(s).data(), samples.wo.col(s).data(), rgb);
    for (int c = 0; c < 3; ++c) s2 += (rgb[c] - samples.values(c, s)) * (rgb[c] - samples.values(c, s));
  }
  return samples.size() ? std::sqrt(s2 / (3.0 * double(samples.size()))) : 0.0;
}

using detail::quiet_ceres;

BrdfFit solve_from(const BrdfModel& model, const Transform& tr, const BrdfSamples& samples,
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
    const ParameterInfo& pi = tr.info[std::size_t(i)];
    double lo = pi.lower, hi = pi.upper;
    if (pi.log_scale) {
      lo = std::log(lo);
      hi = std::log(hi);
    }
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
  fit.rms = rms_of(model, fit.params, samples);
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
  std::string at_bound;
  for (std::size_t i = 0; i < tr.info.size(); ++i) {
    const ParameterInfo& pi = tr.info[i];
    if (pi.colour) continue;
    const double v = fit.params[i], lo = pi.lower, hi = pi.upper;
    const double tol = 1e-6 * std::max({1.0, std::fabs(lo), std::fabs(hi)});
    const bool low = std::isfinite(lo) && (pi.log_scale ? v <= lo * (1 + 1e-6) : v - lo <= tol);
    const bool high = std::isfinite(hi) && (pi.log_scale ? v >= hi * (1 - 1e-6) : hi - v <= tol);
    if (low || high) at_bound += concat(at_bound.empty() ? "" : ", ", pi.name, " = ", v, " at its ", low ? "lower" : "upper", " bound");
  }
  if (!at_bound.empty()) {
    if (s.status == Status::Success) s.status = Status::NoConvergence;
    s.message += "; bound-limited: " + at_bound;
  }
  return fit;
}

}  // namespace

Eigen::MatrixXd parameter_covariance(const BrdfModel& model, const std::vector<double>& params,
                                     const BrdfSamples& samples, double sigma2, FitSpace space) {
  Transform tr{model.parameters()};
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
  return Transform{model.parameters()}.to_internal(params);
}

std::vector<double> from_internal_parameters(const BrdfModel& model, const std::vector<double>& internal) {
  return Transform{model.parameters()}.to_model(internal);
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
  return rms_of(model, params, samples);
}

BrdfFit fit_brdf(const BrdfSamples& samples, const BrdfFitOptions& o) {
  samples.validate("BRDF samples");
  o.validate(samples);
  Transform tr{o.model.parameters()};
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

SvbrdfFit fit_svbrdf(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const Eigen::MatrixXd& values,
                     const BrdfFitOptions& o) {
  const Index S = wi.cols(), texels = values.rows();
  if (values.cols() != 3 * S)
    throw InputError(concat("SVBRDF values have ", values.cols(), " columns, expected 3 x ", S, " samples"));
  BrdfSamples probe{wi, wo, Eigen::Matrix3Xd::Zero(3, S), {}};
  probe.validate("SVBRDF sample directions");
  o.validate(probe);
  const int threads = o.threads;
  ThreadScope scope(threads);
  Stopwatch clock;
  ProgressReporter report(o.progress, "per-texel fit", std::size_t(texels));
  SvbrdfFit out;
  out.params.setConstant(texels, o.model.parameter_count(), std::numeric_limits<double>::quiet_NaN());
  out.rms.setConstant(texels, std::numeric_limits<double>::quiet_NaN());
  out.status.assign(std::size_t(texels), Status::Cancelled);  // until fitted
  constexpr Index kChunk = 256;
  bool cancelled = false;
  Index done = 0;
  for (Index c0 = 0; c0 < texels && !cancelled; c0 += kChunk) {
    const Index c1 = std::min(texels, c0 + kChunk);
#pragma omp parallel for schedule(dynamic)
    for (Index t = c0; t < c1; ++t) {
      BrdfSamples s{wi, wo, Eigen::Matrix3Xd(3, S), {}};
      for (Index k = 0; k < S; ++k)
        for (int c = 0; c < 3; ++c) s.values(c, k) = values(t, 3 * k + c);
      BrdfFitOptions ot = o;
      ot.seed = o.seed + std::uint64_t(t);
      std::vector<double> first = o.initial.empty() ? o.model.typical_parameters() : o.initial;
      fit_colours(o.model, first, s);
      ot.initial = first;
      const BrdfFit f = fit_brdf(s, ot);
      for (std::size_t i = 0; i < f.params.size(); ++i) out.params(t, Index(i)) = f.params[i];
      out.rms(t) = f.rms;
      out.status[std::size_t(t)] = f.summary.status;
    }
    done = c1;
    cancelled = !report.update(std::size_t(c1), concat("mean rms ", out.rms.head(c1).mean()));
  }
  out.model = o.model;
  out.summary.method = "fit-" + o.model.spec();
  out.summary.status = cancelled ? Status::Cancelled : Status::Success;
  out.summary.iterations = 1;
  out.summary.total_seconds = clock.seconds();
  out.summary.threads_requested = threads;
  out.summary.threads_used = ThreadScope::current();
  out.summary.options = o.describe();
  const auto unconverged = std::count_if(out.status.begin(), out.status.begin() + done,
                                         [](Status st) { return st != Status::Success; });
  out.summary.message = concat(done, " of ", texels, " texels fitted, mean rms ", done ? out.rms.head(done).mean() : 0.0,
                               " 1/sr", unconverged ? concat("; ", unconverged, " did not converge") : std::string());
  return out;
}

}  // namespace aptk
