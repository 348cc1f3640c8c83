#pragma once
// The `fitted` alpha strategy: a parametric family of luminaire-selection probabilities whose
// parameters dlfit fits offline to a scene or a shot (docs/alpha_fitting.md).
//
// At a shading point x, each luminaire i that can contribute has six features f_ik (below). Each is
// divided by its mean over those luminaires (so a scene's units and scale drop out), clamped below
// at kFeatureClamp and logged: g_ik = log(max(f_ik / mean_k, kFeatureClamp)). A feature that has no
// meaning for a luminaire (the sun's distance, say) is marked undefined and gives g_ik = 0. Then
//
//   s_i     = sum_k theta_k g_ik + theta_sun [i is the sun]
//   alpha_i = (1 - floor) exp(s_i) / sum_j exp(s_j) + floor / N_c
//
// over the N_c luminaires that can contribute (alpha_i = 0 for the rest). Since floor >= kMinFloor
// for every parameter value, no luminaire that can contribute gets alpha_i = 0: the false-zero rule
// holds however the fit comes out. The family holds the paper's strategies as special cases:
// theta = 0 is uniform, theta_estimate = 1 is `estimate` (up to the clamp), theta_power = 1 is
// `power`, and theta_solid_angle = 1 is the unoccluded solid angle's share.

#include <directlight/export.h>
#include <directlight/visibility_grid.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace dl {

// The features of one luminaire at a shading point, in their own units; kUndefined where the
// feature has no meaning for the luminaire.
enum Feature : int {
  kFeatureEstimate,      // the paper's unoccluded estimate: luminance of Eq. 3 with V = 1 at one
                         // random point, hashed from x and i (estimate_u; the `estimate` weight)
  kFeaturePower,         // emitted power, luminance of W (the sun: irradiance times the scene's
                         // bounding disc, as `power` does)
  kFeatureDistance,      // m, from x to the luminaire's centre (triangle: centroid); sun: undefined
  kFeatureCosReceiver,   // cosine at x between the normal and the direction to the centre, >= 0
  kFeatureCosLuminaire,  // cosine at the centre between the emitting normal and the direction to x,
                         // >= 0 (a sphere: 1; the sun: undefined)
  kFeatureSolidAngle,    // sr, subtended at x (triangle: exact; sphere: its cone); sun: undefined
  kFeatureCount
};
inline constexpr std::array<std::string_view, kFeatureCount> kFeatureNames = {
    "estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle"};
inline constexpr float kUndefined = -1.0f;
inline constexpr double kFeatureClamp = 1e-6;

struct DL_API LuminaireFeatures {
  std::array<float, kFeatureCount> value{};  // >= 0, or kUndefined
  bool contributes = false;  // in the union and can_contribute at x: alpha_i > 0 iff this holds
  bool is_sun = false;
};

// The parameters theta: one exponent per feature, the sun's log-bias, and the uniform floor.
inline constexpr std::size_t kParameterSun = kFeatureCount;
inline constexpr std::size_t kParameterFloor = kFeatureCount + 1;
inline constexpr std::size_t kParameterCount = kFeatureCount + 2;
inline constexpr std::array<std::string_view, kParameterCount> kParameterNames = {
    "estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle", "sun", "floor"};
inline constexpr double kMinFloor = 1e-3;  // floor is in [kMinFloor, 1]
inline constexpr double kMaxExponent = 10.0;  // each feature's exponent is in [-10, 10]
inline constexpr double kMaxSunBias = 20.0;   // the sun's bias is in [-20, 20]

struct DL_API AlphaModel {
  AlphaModel() = default;
  // The six-feature family with these parameters (AlphaModel{{...}} as before the grid existed).
  AlphaModel(const std::array<double, kParameterCount>& parameters) : theta(parameters) {}  // NOLINT

  // The start of every fit: `estimate` with the default false-zero floor of 0.1.
  std::array<double, kParameterCount> theta = {1, 0, 0, 0, 0, 0, 0, 0.1};
  // Set: `fitted` is the light tree times this learned visibility (visibility_grid.h), O(log N),
  // and theta is unused. Null: the six-feature family above, O(N).
  std::shared_ptr<const VisibilityGrid> visibility;
};

// Reads a params.json written by dlfit: its "parameters" object (every name of kParameterNames,
// finite and within the bounds above) or its "visibility" object (the grid of visibility_grid.h:
// "cells" [nx, ny, nz], "min" and "max" [x, y, z], "lanes", "tree_leaf_size", "log_weights", a
// flat array of nx ny nz (lanes + 1) finite numbers, clamped to +-kMaxLogVisibility), not both.
// Throws dl::Error naming the file and what is wrong.
DL_API AlphaModel load_alpha_model(const std::string& path);

// g_ik = log(max(f_ik / mean_k, kFeatureClamp)) of the family above for one shading point's
// luminaires (0 where undefined or not contributing): the part that does not depend on theta.
using LogFeatures = std::array<float, kFeatureCount>;
DL_API void log_features(std::span<const LuminaireFeatures> f, std::span<LogFeatures> g);

// alpha_i from the features and their logs g (log_features), into alpha (same size as f); all 0
// if none contributes. A template so that dlfit differentiates this very function with Ceres'
// automatic derivatives (T = ceres::Jet) while the renderer runs it with T = double.
template <typename T>
void fitted_alphas(std::span<const LuminaireFeatures> f, std::span<const LogFeatures> g,
                   const T* theta, std::span<T> alpha) {
  using std::exp;
  // s_i into alpha, and its largest value so that exp() cannot overflow.
  T largest(0.0);
  int contributing = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    alpha[i] = T(0.0);
    if (!f[i].contributes) continue;
    T s = f[i].is_sun ? theta[kParameterSun] : T(0.0);
    for (int k = 0; k < kFeatureCount; ++k) s += theta[k] * static_cast<double>(g[i][k]);
    alpha[i] = s;
    if (contributing++ == 0 || s > largest) largest = s;
  }
  if (contributing == 0) return;

  T total(0.0);
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f[i].contributes) total += (alpha[i] = exp(alpha[i] - largest));
  const T floor = theta[kParameterFloor];
  const T share = floor / static_cast<double>(contributing);
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f[i].contributes) alpha[i] = (1.0 - floor) * alpha[i] / total + share;
}

// The same, computing the logs on the way (convenient where the features change every call).
template <typename T>
void fitted_alphas(std::span<const LuminaireFeatures> f, const T* theta, std::span<T> alpha) {
  std::vector<LogFeatures> g(f.size());
  log_features(f, g);
  fitted_alphas<T>(f, g, theta, alpha);
}

}  // namespace dl
