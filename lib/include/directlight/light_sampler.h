#pragma once
// Choosing a luminaire at a shading point: the union estimator's alpha_i (Shirley & Wang, sec. 3),
// as an object that can be asked again. sample(ctx, u) picks luminaire i with probability
// alpha_i(ctx) and returns it with that probability; pmf(ctx, i) returns alpha_i(ctx) for any i
// (what MIS needs). Both are deterministic functions of their arguments: where a strategy needs a
// random point on a luminaire (the paper's estimate), the point comes from a hash of the context
// and the luminaire, never from the caller's stream, so pmf() answers exactly as sample() did.
//
// Thread safety: a LightSampler is immutable after construction; every method is const and may
// be called from any number of threads at once.

#include <directlight/export.h>
#include <directlight/alpha_model.h>
#include <directlight/bsdf.h>
#include <directlight/luminaire.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>

namespace dl {

// How alpha_i is chosen (dlrender's --alpha):
//   uniform  1/N over every luminaire of the union, O(1): one that cannot contribute at the point
//            simply returns nothing when chosen;
//   power    proportional to emitted power (the sun: irradiance times the scene's cross-section)
//            plus the uniform floor, O(1) with an alias table;
//   estimate proportional to Eq. 3 with the visibility set to one, at one hashed point of each
//            luminaire, with the false-zero guard; O(N) per shading point;
//   center   the same at each luminaire's centre: Figure 10's flawed variant, kept to show it;
//   fitted   fitted offline by dlfit: with a visibility grid (AlphaModel::visibility), the tree
//            below with its top nodes weighed by a learned visibility per cell, O(log N)
//            (visibility_grid.h); without, the six-feature family of alpha_model.h, O(N);
//   tree     a light tree over the triangles and spheres, O(log N): descend by a conservative
//            bound of each node's unoccluded contribution, then choose within a small cluster by
//            the paper's estimate. The sun, if in the union, is weighed against the tree's root.
enum class AlphaStrategy { Uniform, Power, Estimate, Center, Fitted, Tree };

DL_API AlphaStrategy parse_alpha_strategy(std::string_view name);  // throws dl::Error listing the names
DL_API std::string_view to_string(AlphaStrategy a);

// What a strategy may know of the shading point.
struct DL_API LightSampleContext {
  glm::vec3 p{0.0f};    // the shading point
  glm::vec3 n{0.0f};    // unit geometric normal, on the viewer's side
  glm::vec3 ns{0.0f};   // unit shading normal (0: the same as n); not used yet
  glm::vec3 wo{0.0f};   // unit direction towards the viewer (0: unknown); needed for Phong lobes
  const Bsdf* bsdf = nullptr;  // the surface's reflection for the estimates (null: Lambertian)
};

struct DL_API SampledLight {
  std::uint32_t index = 0;  // into the LightSet
  float p = 0.0f;           // the discrete probability with which it was chosen, > 0
};

struct DL_API LightSamplerOptions {
  AlphaStrategy strategy = AlphaStrategy::Estimate;
  bool exclude_sun = false;     // sun+union: the sun is sampled on its own, never chosen here
  // The false-zero guard of `uniform`-mixing strategies (estimate, center, power, and the tree's
  // clusters): alpha_i = 0 only where luminaire i cannot contribute; every other luminaire keeps
  // at least `floor / N_c`. Off, `estimate` and `center` may miss a contributing luminaire
  // (Figure 10's bias). `uniform`, `fitted` and the tree's descent are never biased.
  bool false_zero_guard = true;
  float floor = 0.1f;           // in (0, 1]
  AlphaModel model;             // `fitted`'s parameters
  int tree_leaf_size = 1;       // `tree`: the most luminaires of a cluster chosen by estimate
};

class DL_API LightSampler {
 public:
  virtual ~LightSampler() = default;

  // A luminaire for u in [0, 1), or nothing if none can contribute at ctx.
  virtual std::optional<SampledLight> sample(const LightSampleContext& ctx, float u) const = 0;
  // The probability that sample(ctx, .) returns luminaire i (0 if it never does).
  virtual float pmf(const LightSampleContext& ctx, std::size_t i) const = 0;

  // sample() for each u[j] into out[j] (p = 0 where nothing is chosen): the strategies that build
  // an O(N) table per point build it once for all of them.
  virtual void sample_many(const LightSampleContext& ctx, std::span<const float> u,
                           std::span<SampledLight> out) const;
  // sample(ctx[j], u[j]) for many points into out[j] (p = 0 where nothing is chosen), the same
  // choices: the tree descends four points at once, level by level.
  virtual void sample_points(std::span<const LightSampleContext> ctx, std::span<const float> u,
                             std::span<SampledLight> out) const;
  // pmf() of every luminaire into out (size: the number of luminaires).
  virtual void pmfs(const LightSampleContext& ctx, std::span<float> out) const;
};

// The strategy `options.strategy` over `lights`, which must outlive it (it is read, not copied).
// Throws dl::Error for `tree` options out of range, and for a visibility grid that is not of
// this scene's light tree.
// The tree's build (`tree`, and `fitted` with a grid) is parallel over the caller's TBB task
// arena (all cores by default; run it in a tbb::task_arena of one for one thread), and makes the
// same tree on any number of threads.
DL_API std::unique_ptr<LightSampler> create_light_sampler(const LightSet& lights,
                                                   const LightSamplerOptions& options);

// The two numbers in [0, 1) from which the estimates draw their point on luminaire i
// (LightSet::sample_for_estimate) at the shading point p: a hash of p and i, so the same point
// always gets the same estimate, and different points independent ones.
DL_API glm::vec2 estimate_u(const glm::vec3& p, std::size_t i);

// The features of alpha_model.h for every luminaire at ctx (only those in the bit mask `needed`;
// the others are left 0): `contributes` is false for those that cannot contribute and, with
// exclude_sun, for the sun. The estimate's point is the hashed one every strategy uses.
DL_API void luminaire_features(const LightSet& lights, const LightSamplerOptions& options,
                        const LightSampleContext& ctx, std::span<LuminaireFeatures> out,
                        unsigned needed = (1u << kFeatureCount) - 1);

}  // namespace dl
