#pragma once
// Direct lighting at a surface point: the estimators of Shirley & Wang, sec. 3-5.
//   per-light  one shadow ray to every luminaire, each point drawn from its own density (Eq. 6);
//   union      one shadow ray to the union of all luminaires: luminaire i chosen with probability
//              alpha_i, then a point on it, so the density is alpha_i p_i (Eq. 7 and 8);
//   sun+union  one shadow ray to the sun and one to the union of the other luminaires (sec. 5).
// The sun counts as one more luminaire in `union`. K shadow rays per viewing ray average K
// independent union samples (secondary estimators) drawn from one alpha distribution.

#include <directlight/alpha_model.h>
#include <directlight/rng.h>
#include <directlight/scene.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <string_view>

namespace dl {

struct ShadingPoint {
  glm::vec3 point{0.0f};    // on the surface
  glm::vec3 normal{0.0f};   // unit geometric normal, on the side the viewer is (-wo . normal <= 0)
  glm::vec3 wo{0.0f};       // unit direction towards the viewer
  const Material* material = nullptr;
};

// Reflected radiance (W sr^-1 m^-2) of Lambertian plus normalized Phong reflection, for unit
// directions wi (towards the light) and wo (towards the viewer) on the normal's side.
glm::vec3 eval_brdf(const Material& m, const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo);

enum class EstimatorMode { PerLight, Union, SunPlusUnion };

// How alpha_i is chosen at a shading point (sec. 3):
//   uniform  1/N over the luminaires that can contribute;
//   power    proportional to emitted power (the sun: irradiance times the scene's cross-section);
//   estimate proportional to Eq. 3 with the visibility set to one, at one random point of each
//            luminaire (random numbers independent of those that sample the chosen luminaire);
//   center   the same at each luminaire's centre: Figure 10's flawed variant, kept to show it;
//   fitted   the parametric family of alpha_model.h with EstimatorOptions::model's parameters
//            (fitted offline by dlfit), which keeps its own floor and so is never biased.
enum class AlphaStrategy { Uniform, Power, Estimate, Center, Fitted };

EstimatorMode parse_estimator_mode(std::string_view name);  // "per-light", "union", "sun+union"
AlphaStrategy parse_alpha_strategy(std::string_view name);  // "uniform", "power", "estimate", "center",
                                                            // "fitted"
std::string_view to_string(EstimatorMode m);
std::string_view to_string(AlphaStrategy a);

struct EstimatorOptions {
  EstimatorMode mode = EstimatorMode::Union;
  AlphaStrategy alpha = AlphaStrategy::Estimate;
  // The false-zero guard: alpha_i = 0 only where luminaire i cannot contribute (can_contribute);
  // every other luminaire keeps at least alpha_floor / N_c of the probability (N_c: the number
  // that can contribute). Off, `estimate` and `center` may give a luminaire that does contribute
  // alpha_i = 0, and the estimator is biased (Figure 10).
  bool false_zero_guard = true;
  float alpha_floor = 0.1f;  // the share of probability spread uniformly, in (0, 1]
  int shadow_rays = 1;       // K >= 1: union samples per estimate (per-light: rays per luminaire)
  AlphaModel model;          // the parameters of `fitted` (load_alpha_model reads dlfit's file)
};

class DirectLighting {
 public:
  DirectLighting(const Scene& scene, EstimatorOptions options);

  // Estimated direct radiance (W sr^-1 m^-2) leaving sp along sp.wo. Every random number comes
  // from `rng`; `shadow_rays` is incremented by the number of rays cast. Never throws.
  glm::vec3 estimate(const ShadingPoint& sp, Rng& rng, std::uint64_t& shadow_rays) const;

  // The union's selection probabilities at sp, one per luminaire (the sun's is 0 in sun+union),
  // summing to 1, or all 0 if none can contribute (or, with the guard off, if every one that can
  // is estimated at 0). Draws from rng as estimate() does.
  void alphas(const ShadingPoint& sp, Rng& rng, std::span<float> out) const;

  // The features of alpha_model.h for every luminaire at sp; `contributes` is false for those
  // that cannot contribute and, in sun+union, for the sun. Draws from rng as `estimate` does.
  void features(const ShadingPoint& sp, Rng& rng, std::span<LuminaireFeatures> out) const;

  // Luminaire i's own estimator, Eq. 3 with visibility for one point of its density (u):
  // f Le cos V / p_i (a delta sun: f E cos V). Casts at most one shadow ray.
  glm::vec3 light_estimate(std::size_t i, const ShadingPoint& sp, glm::vec2 u,
                           std::uint64_t& shadow_rays) const;

  const EstimatorOptions& options() const { return options_; }

 private:
  float weight(std::size_t i, const ShadingPoint& sp, Rng& rng) const;
  float power(std::size_t i) const;  // luminance of the emitted power, the sun's over the scene
  void features(const ShadingPoint& sp, Rng& rng, std::span<LuminaireFeatures> out,
                unsigned needed) const;

  const Scene* scene_;
  EstimatorOptions options_;
  std::ptrdiff_t sun_ = -1;          // index of the sun in the light set, -1 if none
  float sun_cross_section_ = 0.0f;   // m^2: the scene's bounding disc, for the sun's `power`
  unsigned fitted_features_ = 0;     // bit k: `fitted` has a nonzero exponent for feature k
};

// The per-light estimate of Eq. 6 with each luminaire's own density: one shadow ray each.
glm::vec3 estimate_direct_per_light(const Scene& scene, const ShadingPoint& sp, Rng& rng,
                                    std::uint64_t& shadow_rays);

}  // namespace dl
