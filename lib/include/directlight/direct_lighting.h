#pragma once
// Direct lighting at a surface point: the estimators of Shirley & Wang, sec. 3-5.
//   per-light  one shadow ray to every luminaire, each point drawn from its own density (Eq. 6);
//   union      one shadow ray to the union of all luminaires: luminaire i chosen with probability
//              alpha_i, then a point on it, so the density is alpha_i p_i (Eq. 7 and 8);
//   sun+union  one shadow ray to the sun and one to the union of the other luminaires (sec. 5).
// The sun counts as one more luminaire in `union`. K shadow rays per viewing ray average K
// independent union samples (secondary estimators) drawn from one alpha distribution. The union's
// choice of luminaire is a LightSampler's (light_sampler.h); nothing else picks luminaires.

#include <directlight/export.h>
#include <directlight/bsdf.h>
#include <directlight/light_sampler.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

namespace dl {

struct DL_API ShadingPoint {
  glm::vec3 point{0.0f};    // on the surface
  glm::vec3 normal{0.0f};   // unit geometric normal, on the side the viewer is (-wo . normal <= 0)
  glm::vec3 wo{0.0f};       // unit direction towards the viewer
  // The reflection (bsdf.h): the caller's own, or the library's PhongBsdf of a hit's material;
  // null: Lambertian of albedo 1. Used only during the call it is passed to.
  const Bsdf* bsdf = nullptr;
};

// One shadow ray of an estimate, and what it adds to the estimate if nothing blocks it.
struct DL_API ShadowRay {
  Ray ray;
  glm::vec3 value{0.0f};
  std::uint32_t light = 0;  // the luminaire it is traced to (its index in the LightSet)
};

// `auto` (resolve_mode) is `sun+union` when the scene has a sun; else, with the default `tree`
// alpha, `per-light` for at most kAutoPerLightMax luminaires and `union` beyond. Measured with the
// Sobol sampler (docs/light_sampling.md, "The automatic mode"): one ray to every luminaire shares the
// viewing ray, needs no choice and stratifies each luminaire's points, and was 1.2-40x as efficient
// as the union on every scene of 2-256 luminaires without a sun; its cost per sample grows with N,
// which the bound keeps to 32 shadow rays. Any other alpha means a union that uses it.
enum class EstimatorMode { PerLight, Union, SunPlusUnion, Auto };
inline constexpr std::size_t kAutoPerLightMax = 32;

DL_API EstimatorMode parse_estimator_mode(std::string_view name);  // "per-light", "union", "sun+union",
                                                            // "auto"
DL_API std::string_view to_string(EstimatorMode m);
// The mode `auto` stands for with these luminaires and this alpha (any other mode is itself).
DL_API EstimatorMode resolve_mode(EstimatorMode m, const LightSet& lights,
                                  AlphaStrategy alpha = AlphaStrategy::Tree);

inline constexpr int kMaxSunRays = 64;

struct DL_API EstimatorOptions {
  EstimatorMode mode = EstimatorMode::Auto;
  SamplingOptions densities;  // the point on a luminaire (luminaire.h; dlrender's defaults)
  AlphaStrategy alpha = AlphaStrategy::Tree;  // the union's luminaire choice (light_sampler.h)
  // The false-zero guard (LightSamplerOptions::false_zero_guard): off, `estimate` and `center`
  // may give a luminaire that does contribute alpha_i = 0, and the estimator is biased (Fig. 10).
  bool false_zero_guard = true;
  float alpha_floor = 0.1f;  // the share of probability spread uniformly, in (0, 1]
  int shadow_rays = 1;       // K >= 1: union samples per estimate (per-light: rays per luminaire)
  // sun+union: the sun's rays per estimate, S in [1, kMaxSunRays], each weighed 1 / S, their
  // points one stratified set (Sampler::get2d_set). S = 1 stratifies its point with the pixel
  // jitter instead (Sampler::get2d_with_first).
  int sun_rays = 4;
  AlphaModel model;          // the parameters of `fitted` (load_alpha_model reads dlfit's file)
  int tree_leaf_size = 1;    // `tree`: luminaires per cluster, in [1, 64] (1: measured best)
  // Multiple importance sampling (Veach 1995): beside each light sample one sample of the Bsdf,
  // traced to the first surface it hits, the two combined by the power heuristic with the light
  // sampler's pmf and the luminaire's pdf. Only at points whose Bsdf has a glossy lobe (its
  // bound() has a specular part, or it gives no bound): Lambertian points, and a delta sun, are
  // light-sampled alone.
  bool mis = false;
};

// Lifetime and threads: a DirectLighting keeps a pointer to its Scene, which must outlive it, and
// is immutable once built: every method is const and may be called from any number of threads at
// once, each with its own Sampler.
class DL_API DirectLighting {
 public:
  // Throws dl::Error for options out of range (a tree leaf size or sun_rays outside [1, 64]).
  // Builds the light sampler, in parallel over the caller's TBB task arena (create_light_sampler).
  DirectLighting(const Scene& scene, EstimatorOptions options);

  // Estimated direct radiance (W sr^-1 m^-2) leaving sp along sp.wo. Every random number is the
  // sampler's next dimension, in the order sampler.h names; `shadow_rays` is incremented by the
  // number of rays cast. Never throws.
  glm::vec3 estimate(const ShadingPoint& sp, Sampler& sampler, std::uint64_t& shadow_rays) const;

  // The estimate in two steps, for a renderer that traces rays in batches: appends the shadow
  // rays of one estimate to `out`, drawing the same numbers from `sampler` as estimate() does;
  // the estimate is the returned value plus the values of those rays that nothing blocks.
  // (estimate() is this with each ray traced at once.) The returned value is what needs no ray
  // from the caller: with MIS the BSDF samples, traced here because what they hit decides their
  // value (`traced` counts them); else 0. Never throws but for out of memory.
  glm::vec3 shadow_rays(const ShadingPoint& sp, Sampler& sampler, std::vector<ShadowRay>& out,
                        std::uint64_t& traced) const;

  // The estimates of many points at once: for each j, what shadow_rays(points[j], *samplers[j],
  // ...) does, its rays appended to `out` with j beside each in `owners`, its returned value
  // added to resolved[j]. The same numbers, rays and values as point by point; the rays' order
  // differs (per-light's Lambertian points are evaluated luminaire by luminaire, spheres four
  // points at a time in SIMD lanes). Never throws but for out of memory.
  void shadow_rays(std::span<const ShadingPoint> points, std::span<Sampler* const> samplers,
                   std::vector<ShadowRay>& out, std::vector<std::uint32_t>& owners,
                   std::span<glm::vec3> resolved, std::uint64_t& traced) const;

  // The union's selection probabilities at sp, one per luminaire (the sun's is 0 in sun+union):
  // the light sampler's pmf of each, summing to 1, or all 0 if it chooses none.
  void alphas(const ShadingPoint& sp, std::span<float> out) const;

  // The features of alpha_model.h for every luminaire at sp; `contributes` is false for those
  // that cannot contribute and, in sun+union, for the sun.
  void features(const ShadingPoint& sp, std::span<LuminaireFeatures> out) const;

  // Luminaire i's own estimator, Eq. 3 with visibility for one point of its density (u):
  // f Le cos V / p_i (a delta sun: f E cos V). Casts at most one shadow ray.
  glm::vec3 light_estimate(std::size_t i, const ShadingPoint& sp, glm::vec2 u,
                           std::uint64_t& shadow_rays) const;

  // The options, with `mode` resolved (never Auto).
  const EstimatorOptions& options() const { return options_; }
  // The union's luminaire choice (per-light mode has one too, unused).
  const LightSampler& light_sampler() const { return *sampler_; }
  // The scene's luminaires with the estimator's densities (what its light samples are drawn by).
  const LightSet& lights() const { return *lights_; }
  static LightSampleContext context(const ShadingPoint& sp);

 private:
  // Luminaire i's shadow ray for the point u, its value times `weight`, and with MIS times the
  // power heuristic's weight of a light strategy of density `strategy` times the luminaire's pdf
  // (its number of samples times the choice's probability; 0: no MIS weight); false if it
  // carries nothing (no ray is needed).
  bool shadow_ray(std::size_t i, const LightSampleContext& ctx, glm::vec2 u, float weight,
                  ShadowRay& out, float strategy) const;
  // ... for the sample s of luminaire i, already drawn.
  bool shadow_ray(std::size_t i, const LightSampleContext& ctx, const LightSample& s, float weight,
                  ShadowRay& out, float strategy) const;
  // The shadow rays of one estimate, each handed to emit(write), write(ShadowRay&) filling one
  // in the emitter's place and returning whether it carries anything; returns the BSDF samples'
  // part. sun_rays: the sun's part of sun+union (f: the point's Bsdf::constant() unless
  // f_varies; drawn: its set of points, null to draw them); union_ray: the ray of one union
  // choice.
  template <typename Emit>
  glm::vec3 generate(const ShadingPoint& sp, Sampler& sampler, std::uint64_t& traced,
                     Emit&& emit) const;
  template <typename Emit>
  void sun_rays(const LightSampleContext& ctx, bool f_varies, glm::vec3 f, Sampler& sampler,
                const glm::vec2* drawn, bool glossy_point, bool mis, Emit&& emit) const;
  template <typename Emit>
  void union_ray(const LightSampleContext& ctx, const SampledLight& c, glm::vec2 u, float inv_k,
                 float light_count, Emit&& emit) const;
  // MIS: K BSDF samples, each traced to what it hits, weighed against the light strategies.
  glm::vec3 bsdf_samples(const LightSampleContext& ctx, Sampler& sampler,
                         std::uint64_t& traced) const;

  const Scene* scene_;
  std::shared_ptr<const LightSet> lights_;  // the scene's, with options_.densities (a stable
                                            // address: the light sampler refers to it)
  EstimatorOptions options_;
  LightSamplerOptions sampler_options_;
  std::shared_ptr<const LightSampler> sampler_;
  std::ptrdiff_t sun_ = -1;  // index of the sun in the light set, -1 if none
};

// The per-light estimate of Eq. 6 with each luminaire's own density: one shadow ray each.
DL_API glm::vec3 estimate_direct_per_light(const Scene& scene, const ShadingPoint& sp, Sampler& sampler,
                                    std::uint64_t& shadow_rays);

}  // namespace dl
