#pragma once
// What the light samplers share (internal): the paper's per-luminaire estimate at a hashed point,
// and the guarded alpha table of a set of luminaires.

#include <directlight/bsdf.h>
#include <directlight/light_sampler.h>

#include "lanes.h"
#include "light_sample4.h"
#include "sampling_math.h"

#include <cstdint>
#include <span>

namespace dl::detail {

// Eq. 3 for one sampled point with the visibility left out: f Le cos(theta) / p, with f the
// context's BRDF (Lambertian of albedo 1 without a material). Inline: its vec3 came back from a
// call through memory, and the caller's reads of it stalled on the stores (perf, cornell2).
inline glm::vec3 unoccluded(const LightSample& s, const LightSampleContext& ctx) {
  if (s.pdf <= 0.0f || s.Le == glm::vec3(0.0f)) return glm::vec3(0.0f);
  const float cos_theta = glm::dot(ctx.n, s.wi);
  if (cos_theta <= 0.0f) return glm::vec3(0.0f);
  const glm::vec3 f = ctx.bsdf ? ctx.bsdf->eval(ctx.n, s.wi, ctx.wo) : glm::vec3(1.0f / kPi);
  return f * s.Le * (cos_theta / s.pdf);
}

// unoccluded for four samples in SIMD lanes, in two steps around f, the same values to the bit.
// The first: the lanes whose sample carries light to the front of its point's tangent plane
// (normal n), and their cosines.
inline m4 reaches4(const LightSample4& s, const V4& n, f4& cos_theta) {
  cos_theta = dot(n, s.wi);
  return ~(s.pdf <= 0.0f) & ~zero4(s.Le) & ~(cos_theta <= 0.0f);
}
// The second, with f in the lanes of `live`: f Le cos / p, and `live` cleared where that is 0.
inline V4 unoccluded4(const LightSample4& s, const V4& f, f4 cos_theta, m4& live) {
  const V4 value = f * s.Le * (cos_theta / s.pdf);
  live &= ~zero4(value);
  return value;
}

// f toward lane l's direction of wi, for unoccluded4: `constant` (the Bsdf's constant(), or 1/pi
// without one) unless f `varies`, else the Bsdf's eval where the lane is live, else 0 (its value
// is not read). constant() is asked once per point, not per lane: it is a virtual call. (A flag
// and a value, not a pointer: with one, the per-light loop took 1.03x its instructions.)
inline glm::vec3 lane_f(bool varies, const glm::vec3& constant, const LightSampleContext& ctx,
                        const V4& wi, int l, bool live) {
  if (!varies) return constant;
  return live ? ctx.bsdf->eval(ctx.n, lane(wi, l), ctx.wo) : glm::vec3(0.0f);
}

// The alpha weights of `estimate` (or of `center`, if that is the strategy) for the luminaires
// `members` at ctx, made into probabilities by the false-zero guard (light_sampler.h): out[j] for
// members[j], summing to 1 over the members that can contribute, or all 0 when none can. With
// `uniform_if_none`, members none of which can contribute share the probability uniformly instead
// (the tree's clusters: the mass that reached them must go somewhere; they return nothing).
void guarded_alphas(const LightSet& lights, const LightSamplerOptions& options,
                    const LightSampleContext& ctx, std::span<const std::uint32_t> members,
                    std::span<double> out, bool uniform_if_none = false);

}  // namespace dl::detail
