#pragma once
// dlfit's fit (docs/alpha_fitting.md): the parameters theta of the `fitted` alpha family
// (alpha_model.h) that minimize the union estimator's second moment summed over reference records,
//
//   objective(theta) = sum_r sum_i (m2_ri - (1 - s) m1_ri^2) / alpha_ri(theta)
//
// over the entries that contribute and have m2 > 0, s = choice_variance_share(spp) (below). Ceres
// solves it as least squares, one residual block per record with
// r_i = sqrt((m2_i - (1 - s) m1_i^2) / alpha_i), differentiating dl::fitted_alphas itself.

#include <directlight/alpha_model.h>
#include <directlight/reference_data.h>

#include <array>
#include <cstddef>
#include <functional>
#include <span>
#include <string>

namespace dlfit {

// What the fit weighs. Absolute: every record's second moment as it is, so bright points dominate,
// as they dominate an image's MSE. Relative: each record's second moment and first moment scaled by
// 1 / (mu_r^2 + kRelativeOffset), mu_r = sum_i m1_i, the relative variance that relMSE measures, so
// that dim points count as much as bright ones.
enum class Weighting { Absolute, Relative };
inline constexpr double kRelativeOffset = 0.01;

// Stratified samples (dlfit --spp). One sample's second moment with luminaire i chosen with
// probability alpha_i splits in two: the variance within each luminaire, sum_i (m2_i - m1_i^2) /
// alpha_i, and the choice's, sum_i m1_i^2 / alpha_i - (sum_i m1_i)^2. dlrender's Sobol sampler
// stratifies the choice's dimension over a pixel's spp samples and the tree gives each luminaire
// one interval of it, so each luminaire is chosen about spp alpha_i times instead of a binomial
// number: the choice's variance shrinks about as 1/spp, the within part not at all. The fit
// therefore weighs the choice's part by s = min(1, kChoiceStrata / spp). Fitting the independent
// objective (s = 1) spends samples on the choice's noise the strata have already removed: on
// cornell32 at 32 spp, s = 1 gives 1.26x less image MSE than the tree, kChoiceStrata = 3 1.41x; s =
// 0, the within part alone, 0.37x (it starves luminaires the strata sample less than once per
// pixel). docs/alpha_fitting.md has the table.
inline constexpr int kDefaultSpp = 16;           // dlfit --spp: dlrender's default
inline constexpr double kChoiceStrata = 3.0;     // measured, above
inline double choice_variance_share(int spp) {
  return spp <= kChoiceStrata ? 1.0 : kChoiceStrata / spp;
}
// The part of one luminaire's second moment the objective counts.
inline double counted_moment(double m1, double m2, int spp) {
  return m2 - (1.0 - choice_variance_share(spp)) * m1 * m1;
}

struct FitOptions {
  int max_iterations = 200;        // Levenberg-Marquardt iterations, >= 1
  int threads = 0;                 // residual evaluation threads; 0: all cores
  dl::AlphaModel start;            // the starting point (default: estimate-like)
  // Parameters held at their start by request (dlfit --hold): an exponent held at 0 spares the
  // renderer that feature's computation.
  std::array<bool, dl::kParameterCount> hold{};
  Weighting weighting = Weighting::Absolute;
  int spp = kDefaultSpp;  // the renders' samples per pixel with the Sobol sampler; 1: independent
  // Asked after every iteration; true stops the fit, which then throws dl::Error (dlfit: a signal).
  std::function<bool()> stop;
};

// theta on some data: the sums of the objective above.
struct Evaluation {
  double objective = 0.0;           // sum over records of the counted second moment,
                                    // sum_i (m2 - (1 - s) m1^2) / alpha
  double predicted_variance = 0.0;  // mean over the records that have terms of one sample's
                                    // variance, sum_i (m2 - (1 - s) m1^2) / alpha - s (sum_i m1)^2
                                    // (s = 1: the independent estimator's)
  std::size_t records = 0;          // records in the data, all of them
  std::size_t fitted_records = 0;   // those with at least one term
  std::size_t terms = 0;            // entries that contribute with m2 > 0
};

struct FitResult {
  dl::AlphaModel model;  // the fitted parameters
  Evaluation before;     // at options.start
  Evaluation after;      // at model
  double objective_uniform = 0.0;  // at theta = 0, floor = 1: alpha = 1 / N_c
  // Parameters held at their start: by request (FitOptions::hold), or because no record can move
  // them (no contributing entry has the feature, or no record has a contributing sun or two
  // contributing luminaires).
  std::array<bool, dl::kParameterCount> held{};

  // Ceres' account of the solve. Its costs are 0.5 * objective / cost_scale: the residuals are
  // divided by sqrt(cost_scale), the objective at the start, so that its tolerances do not
  // depend on the scene's units.
  std::string summary;      // Solver::Summary::BriefReport()
  std::string termination;  // CONVERGENCE, NO_CONVERGENCE, ...
  std::string message;      // why the solver stopped
  int iterations = 0;       // steps taken, successful or not (at most FitOptions::max_iterations)
  double seconds = 0.0;     // Ceres' total time
  double initial_cost = 0.0, final_cost = 0.0, cost_scale = 1.0;
  bool successful = false;  // the solution is usable (CONVERGENCE or NO_CONVERGENCE)
};

// Throws dl::Error, without solving, when the data has no records ("no records"), no term
// ("nothing to fit: every luminaire's second moment is 0"), or a non-finite objective at the
// start; and when Ceres gives no usable solution.
FitResult fit(std::span<const dl::ReferenceData> data, const FitOptions& options = {});

// theta on the data (nothing is refused: no terms gives zeros).
Evaluation evaluate(std::span<const dl::ReferenceData> data, const dl::AlphaModel& model,
                    Weighting weighting = Weighting::Absolute, int spp = kDefaultSpp);
double objective(std::span<const dl::ReferenceData> data, const dl::AlphaModel& model,
                 Weighting weighting = Weighting::Absolute, int spp = kDefaultSpp);

// The family as one line, for params.json.
std::string family_formula();

}  // namespace dlfit
