#include "fit.h"
#include "solve.h"

#include <directlight/error.h>

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

namespace dlfit {
namespace {

// --- The records pooled from every file, reduced to what the objective reads ---

struct Term {
  std::size_t index;  // the luminaire among its record's contributing ones
  double m2;          // > 0: counted_moment(m1, m2, spp)
};

struct Record {
  std::span<const dl::LuminaireFeatures> features;  // the contributing luminaires only
  std::span<const dl::LogFeatures> logs;            // their g_ik, which do not depend on theta
  std::span<const Term> terms;
  double m1 = 0.0;  // sum of m1 over the contributing luminaires
};

struct Pool {
  std::vector<dl::LuminaireFeatures> features;
  std::vector<dl::LogFeatures> logs;  // parallel to features
  std::vector<Term> terms;
  std::vector<Record> records;  // those with at least one term
  double choice_share = 1.0;    // choice_variance_share(spp)
  std::size_t total_records = 0;
};

// Luminaires that cannot contribute have alpha = 0 and no moments: they are dropped. Those that
// contribute with m2 = 0 stay, since they still take their share of alpha.
Pool pool(std::span<const dl::ReferenceData> data, Weighting weighting, int spp) {
  Pool p;
  p.choice_share = choice_variance_share(spp);
  struct Offsets {
    std::size_t f0, nf, t0, nt;
    double m1;
  };
  std::vector<Offsets> offsets;
  for (const dl::ReferenceData& d : data) {
    p.total_records += d.size();
    for (std::size_t r = 0; r < d.size(); ++r) {
      Offsets o{p.features.size(), 0, p.terms.size(), 0, 0.0};
      for (const dl::ReferenceEntry& e : d.record(r)) {
        if (!e.features.contributes) continue;
        if (e.m2 > 0.0) p.terms.push_back({o.nf, counted_moment(e.m1, e.m2, spp)});
        o.m1 += e.m1;
        p.features.push_back(e.features);
        ++o.nf;
      }
      o.nt = p.terms.size() - o.t0;
      if (weighting == Weighting::Relative) {
        const double w = 1.0 / (o.m1 * o.m1 + kRelativeOffset);
        for (std::size_t t = o.t0; t < p.terms.size(); ++t) p.terms[t].m2 *= w;
        o.m1 *= std::sqrt(w);
      }
      if (o.nt > 0) {
        offsets.push_back(o);
      } else {  // nothing to weigh: drop its luminaires again
        p.features.resize(o.f0);
      }
    }
  }
  // The logs once per record, here rather than in every evaluation of the fit; spans only once
  // the vectors have stopped growing.
  p.logs.resize(p.features.size());
  p.records.reserve(offsets.size());
  for (const Offsets& o : offsets) {
    const std::span<const dl::LuminaireFeatures> f(p.features.data() + o.f0, o.nf);
    const std::span<dl::LogFeatures> g(p.logs.data() + o.f0, o.nf);
    dl::log_features(f, g);
    p.records.push_back({f, g, {p.terms.data() + o.t0, o.nt}, o.m1});
  }
  return p;
}

Evaluation evaluate(const Pool& p, const double* theta) {
  Evaluation e;
  e.records = p.total_records;
  e.fitted_records = p.records.size();
  e.terms = p.terms.size();
  std::vector<double> alpha;
  double variance = 0.0;
  for (const Record& r : p.records) {
    alpha.resize(r.features.size());
    dl::fitted_alphas<double>(r.features, r.logs, theta, alpha);
    double second = 0.0;
    for (const Term& t : r.terms) second += t.m2 / alpha[t.index];
    e.objective += second;
    variance += second - p.choice_share * r.m1 * r.m1;
  }
  if (!p.records.empty()) e.predicted_variance = variance / static_cast<double>(p.records.size());
  return e;
}

// --- Ceres: one residual block per record, r_i = sqrt(m2_i / cost_scale) / sqrt(alpha_i) ---

struct RecordCost {
  const Record* record;
  std::vector<double> weight;  // sqrt(m2_i / cost_scale), one per term

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    std::vector<T> alpha(record->features.size());
    dl::fitted_alphas<T>(record->features, record->logs, parameters[0], alpha);
    for (std::size_t j = 0; j < record->terms.size(); ++j)
      residuals[j] = weight[j] / sqrt(alpha[record->terms[j].index]);
    return true;
  }
};

// The derivatives of the 8 parameters in one pass.
constexpr int kStride = static_cast<int>(dl::kParameterCount);

// Which parameters some record can move: a parameter no record can move stays at its start
// instead of drifting under the damping. With one contributing luminaire alpha is 1 whatever
// theta is; a softmax does not change when every s_i changes alike, so an exponent moves alpha
// only in a record whose g_ik differ (a feature undefined everywhere has g = 0 everywhere), and
// the sun's bias only in one where the sun contributes beside another luminaire.
std::array<bool, dl::kParameterCount> held_parameters(const Pool& p) {
  std::array<bool, dl::kParameterCount> movable{};
  for (const Record& r : p.records) {
    if (r.features.size() < 2) continue;
    movable[dl::kParameterFloor] = true;
    for (std::size_t i = 0; i < r.features.size(); ++i) {
      if (r.features[i].is_sun) movable[dl::kParameterSun] = true;
      for (int k = 0; k < dl::kFeatureCount; ++k)
        if (r.logs[i][k] != r.logs[0][k]) movable[k] = true;
    }
  }
  std::array<bool, dl::kParameterCount> held{};
  for (std::size_t k = 0; k < dl::kParameterCount; ++k) held[k] = !movable[k];
  return held;
}

void set_bounds(ceres::Problem& problem, double* theta) {
  for (int k = 0; k < dl::kFeatureCount; ++k) {
    problem.SetParameterLowerBound(theta, k, -dl::kMaxExponent);
    problem.SetParameterUpperBound(theta, k, dl::kMaxExponent);
  }
  problem.SetParameterLowerBound(theta, dl::kParameterSun, -dl::kMaxSunBias);
  problem.SetParameterUpperBound(theta, dl::kParameterSun, dl::kMaxSunBias);
  problem.SetParameterLowerBound(theta, dl::kParameterFloor, dl::kMinFloor);
  problem.SetParameterUpperBound(theta, dl::kParameterFloor, 1.0);
}

void clamp_to_bounds(std::array<double, dl::kParameterCount>& theta) {
  for (int k = 0; k < dl::kFeatureCount; ++k)
    theta[k] = std::clamp(theta[k], -dl::kMaxExponent, dl::kMaxExponent);
  theta[dl::kParameterSun] = std::clamp(theta[dl::kParameterSun], -dl::kMaxSunBias, dl::kMaxSunBias);
  theta[dl::kParameterFloor] = std::clamp(theta[dl::kParameterFloor], dl::kMinFloor, 1.0);
}

}  // namespace

std::string family_formula() {
  return "alpha_i = (1 - floor) exp(s_i) / sum_j exp(s_j) + floor / N_c, "
         "s_i = sum_k theta_k log(max(f_ik / mean_k, 1e-6)) + sun [i is the sun], "
         "over the N_c contributing luminaires, k in {estimate, power, distance, cos_receiver, "
         "cos_luminaire, solid_angle}";
}

Evaluation evaluate(std::span<const dl::ReferenceData> data, const dl::AlphaModel& model,
                    Weighting weighting, int spp) {
  return evaluate(pool(data, weighting, spp), model.theta.data());
}

double objective(std::span<const dl::ReferenceData> data, const dl::AlphaModel& model,
                 Weighting weighting, int spp) {
  return evaluate(data, model, weighting, spp).objective;
}

FitResult fit(std::span<const dl::ReferenceData> data, const FitOptions& options) {
  const Pool p = pool(data, options.weighting, options.spp);
  if (p.total_records == 0) throw dl::Error("no records");
  if (p.terms.empty()) throw dl::Error("nothing to fit: every luminaire's second moment is 0");

  FitResult result;
  result.model = options.start;
  clamp_to_bounds(result.model.theta);
  result.before = evaluate(p, result.model.theta.data());
  const double scale = result.before.objective;
  if (!std::isfinite(scale) || !(scale > 0.0))
    throw dl::Error("the objective at the start is " + std::to_string(scale) +
                    ", not a finite positive number");
  {
    dl::AlphaModel uniform;
    uniform.theta.fill(0.0);
    uniform.theta[dl::kParameterFloor] = 1.0;
    result.objective_uniform = evaluate(p, uniform.theta.data()).objective;
  }
  if (!std::isfinite(result.objective_uniform) || !std::isfinite(result.before.predicted_variance))
    throw dl::Error("the objective with uniform alpha is " + std::to_string(result.objective_uniform) +
                    ", not a finite number (moments too large)");

  // --- The problem ---
  double* theta = result.model.theta.data();
  ceres::Problem problem;
  problem.AddParameterBlock(theta, static_cast<int>(dl::kParameterCount));
  for (const Record& r : p.records) {
    auto cost = std::make_unique<RecordCost>();
    cost->record = &r;
    for (const Term& t : r.terms) cost->weight.push_back(std::sqrt(t.m2 / scale));
    auto* function = new ceres::DynamicAutoDiffCostFunction<RecordCost, kStride>(cost.release());
    function->AddParameterBlock(static_cast<int>(dl::kParameterCount));
    function->SetNumResiduals(static_cast<int>(r.terms.size()));
    problem.AddResidualBlock(function, nullptr, theta);
  }
  set_bounds(problem, theta);
  result.held = held_parameters(p);
  for (std::size_t k = 0; k < dl::kParameterCount; ++k) result.held[k] |= options.hold[k];
  std::vector<int> held;
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    if (result.held[k]) held.push_back(static_cast<int>(k));
  if (held.size() == dl::kParameterCount) {
    problem.SetParameterBlockConstant(theta);
  } else if (!held.empty()) {
    problem.SetManifold(theta, new ceres::SubsetManifold(static_cast<int>(dl::kParameterCount), held));
  }

  // --- The solve ---
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = std::max(1, options.max_iterations);
  solver.num_threads = dlfit::solver_threads(options.threads);
  // Stop when a step lowers the cost by less than 1e-9 of it. Ceres' 1e-6 stops some real fits
  // early (sunroom: after 5 steps, 0.3% above the minimum); below 1e-9, Levenberg-Marquardt
  // mostly crawls along a nearly flat valley (power, distance and solid angle are almost
  // collinear), 2-4x the steps for < 1e-7 of the objective. Bounds: Ceres' projected line
  // search (its default) follows each step.
  solver.function_tolerance = 1e-9;
  dlfit::solve(solver, problem, options.stop, scale, result);

  result.after = evaluate(p, theta);
  if (!std::isfinite(result.after.objective))
    throw dl::Error("the objective after the fit is not finite");
  // Levenberg-Marquardt accepts only steps that lower the cost; a fit that found none can still
  // differ from the start by rounding. Never hand back worse than the start.
  if (result.after.objective > result.before.objective) {
    result.model = options.start;
    clamp_to_bounds(result.model.theta);
    result.after = result.before;
  }
  return result;
}

}  // namespace dlfit
