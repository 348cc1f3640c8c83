#pragma once
// Sampling a spherical luminaire from a shading point x (internal; reached through LightSet).

#include <directlight/luminaire.h>

#include "light_sample4.h"

namespace dl::detail {

// The density actually used at x: `area` when x is on or inside the sphere.
SphereSampling effective_sampling(const SphereLuminaire& s, SphereSampling strategy,
                                  const glm::vec3& x);

LightSample sample_sphere(const SphereLuminaire& s, SphereSampling strategy, const glm::vec3& x,
                          glm::vec2 u);
// sample_sphere(s, SolidAngle, x[k], u[k]) for four points at once, in SIMD lanes: the same
// samples to the bit (tests: SphereLanes).
void sample_solid_angle4(const SphereLuminaire& s, const glm::vec3 (&x)[4], const glm::vec2 (&u)[4],
                         LightSample4& out);
// The density of the first sphere point hit along wi (0 if wi misses).
float pdf_sphere(const SphereLuminaire& s, SphereSampling strategy, const glm::vec3& x,
                 const glm::vec3& wi);

}  // namespace dl::detail
