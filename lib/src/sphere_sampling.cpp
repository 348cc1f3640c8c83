// Densities on a spherical luminaire (sec. 2 of the paper, Figs. 2 and 3):
//   area         uniform over the whole sphere, p = 1 / (4 pi r^2); the half facing away from x
//                carries nothing, so at most half the samples are useful;
//   visible      uniform over the cap visible from x, p = 1 / (2 pi r^2 (1 - r/D));
//   solid-angle  uniform in the cone of directions from x to the sphere, p = 1 / (2 pi (1 - cos)).
// A shading point inside or on the sphere (D <= r) has no visible cap and no cone: every density
// falls back to `area` there, whose samples then all face away from x and carry nothing.

#include "sphere_sampling.h"

#include "lanes.h"
#include "sampling_math.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace dl::detail {
namespace {

float distance2(const SphereLuminaire& s, const glm::vec3& x) {
  const glm::vec3 d = x - s.center;
  return glm::dot(d, d);
}

// D <= r (1 + eps): x is on or inside the sphere, within float accuracy. Compared squared
// (D2 = distance2), so that the cone and the visible cap take the only square root.
bool inside(const SphereLuminaire& s, float D2) {
  const float limit = s.radius * (1.0f + 1e-5f);
  return D2 <= limit * limit;
}

// The solid-angle record of the sphere point c + r nrm, drawn with area density pdf_area.
LightSample area_record(const SphereLuminaire& s, const glm::vec3& x, const glm::vec3& nrm,
                        float pdf_area) {
  LightSample out;
  out.point = s.center + s.radius * nrm;
  const glm::vec3 d = out.point - x;
  const float dist2 = glm::dot(d, d);
  if (!(dist2 > 0.0f)) return out;
  out.distance = std::sqrt(dist2);
  out.wi = d / out.distance;
  const float cos_l = -glm::dot(nrm, out.wi);
  out.normal = nrm;
  if (cos_l == 0.0f) return out;
  out.Le = emitted_radiance(s.emission, cos_l);
  out.pdf = pdf_area * dist2 / std::abs(cos_l);
  if (cos_l > 0.0f) {
    // A point facing x: the pdf as pdf_sphere() finds it along wi, from the point first hit (the
    // sampled point to float rounding), so that MIS weighs a light sample with the density a
    // BSDF sample in the same direction is given. Near the silhouette the two formulas differ
    // by far more than rounding (cos_l is small there); where the float ray misses the sphere,
    // the sample keeps its own.
    const float hit = intersect_sphere(x, out.wi, s.center, s.radius);
    if (hit > 0.0f) {
      const glm::vec3 first = (x + hit * out.wi - s.center) / s.radius;
      const float c = std::abs(glm::dot(first, out.wi));
      if (c > 0.0f) out.pdf = pdf_area * hit * hit / c;
    }
  }
  return out;
}

// The cone of directions from x (outside) towards the sphere: sin and cos^2 of its half angle,
// cos^2 as (D - r)(D + r) / D^2 (1 - sin^2 loses a small cos^2 when x is close to the sphere), and
// 1 - cos without cancellation as sin^2 / (1 + cos). 1 / D^2 is taken at once, beside the square
// root D, so that no quantity waits for both a square root and a division after it.
struct Cone {
  float D, inv_D, sin_max, cos2_max, one_minus_cos;
};

Cone cone(const SphereLuminaire& s, float D2) {
  const float inv_D2 = 1.0f / D2;
  const float D = std::sqrt(D2);
  const float inv_D = D * inv_D2;
  const float sin_max = s.radius * inv_D;
  const float cos2_max = (D - s.radius) * (D + s.radius) * inv_D2;
  return {D, inv_D, sin_max, cos2_max, sin_max * sin_max / (1.0f + std::sqrt(cos2_max))};
}

// cos and sin of the angle 2 pi u about an axis.
std::pair<float, float> turn(float u) {
  std::pair<float, float> r;
  sincos_turn(u, r.first, r.second);
  return r;
}

float cone_pdf(const Cone& k) {
  return 1.0f / (2.0f * kPi * k.one_minus_cos);
}

// Uniform in the cone of directions from x (outside) to the sphere. Its own function, so that
// `out` is built in the caller's return slot: returned from a branch of sample_sphere's switch
// it was copied there, and the copy read back in 16-byte pieces what had just been stored as
// floats (a store-forwarding stall per sample).
LightSample sample_solid_angle(const SphereLuminaire& s, const glm::vec3& x, glm::vec2 u, float D2) {
  const Cone k = cone(s, D2);
  const float inv_r = 1.0f / s.radius;          // beside the cone's division: off the chain
  const glm::vec3 axis = (x - s.center) * k.inv_D;  // from the centre towards x
  const DiscPoint d = concentric_disc(u);       // the cone's cross-section, stratified
  const float omc_t = d.r2 * k.one_minus_cos;   // 1 - cos theta of the sampled direction
  const float cos_t = 1.0f - omc_t;
  const float sin2_t = std::max(0.0f, omc_t * (2.0f - omc_t));
  const float sin_t = std::sqrt(sin2_t);
  // The sphere point hit by that direction, found by its angle alpha at the centre (pbrt-v4's
  // construction: no ray-sphere intersection that fails at grazing directions). By the sine
  // rule the point sees x at theta' = asin(ratio) from its normal, ratio = sin_t / sin_max,
  // and alpha = theta' - theta, evaluated without cancellation: the law of cosines loses the
  // digits of a small alpha when x is close to the sphere or far from it (at D = 1.001 r it
  // put a tenth of the samples on the axis and others a fifth of the cone's radius off; at
  // D = 1e4 r, a hundredth). Rationalized, sin alpha = ratio q and the distance D q with
  // q = cos^2_max / (cos_t + sin_max cos theta') (no cancellation: both terms >= 0).
  // ratio^2 is taken from sin^2 theta, so that cos theta' does not wait for sin_t's square root
  // and a division (1 / sin_max = D / r).
  const float inv_sin_max = k.D * inv_r;
  const float ratio = std::min(1.0f, sin_t * inv_sin_max);
  const float ratio2 = std::min(1.0f, sin2_t * (inv_sin_max * inv_sin_max));
  const float cos_l = std::sqrt(1.0f - ratio2);  // cos theta'
  const float q = k.cos2_max / (cos_t + k.sin_max * cos_l);
  const float cos_a = std::min(1.0f, ratio * sin_t + cos_t * cos_l);
  const float sin_a = ratio * q;
  glm::vec3 t, b;
  orthonormal_basis(axis, t, b);
  const glm::vec3 e = t * d.cos_phi + b * d.sin_phi;  // towards the point, across the axis
  LightSample out;
  // Unit to float rounding (cos_a^2 + sin_a^2, cos_t^2 + sin_t^2 = 1): no normalization.
  out.normal = axis * cos_a + e * sin_a;
  out.point = s.center + s.radius * out.normal;
  // The sampled direction itself: re-derived from the rounded point, it was 2e-4 rad off at
  // 1e-4 r from the sphere.
  out.wi = e * sin_t - axis * cos_t;
  out.distance = k.D * q;
  out.Le = emitted_radiance(s.emission, cos_l);
  out.pdf = cone_pdf(k);
  return out;
}

}  // namespace

void sample_solid_angle4(const SphereLuminaire& s, const glm::vec3 (&x)[4], const glm::vec2 (&u)[4],
                         LightSample4& out) {
  // sample_solid_angle line by line, a lane per point.
  const V4 c = splat4(s.center);
  const V4 to_x = gather4(x) - c;
  const f4 D2 = dot(to_x, to_x);
  // Cone
  const f4 inv_D2 = 1.0f / D2;
  const f4 D = sqrt4(D2);
  const f4 inv_D = D * inv_D2;
  const f4 sin_max = s.radius * inv_D;
  const f4 cos2_max = (D - s.radius) * (D + s.radius) * inv_D2;
  const f4 one_minus_cos = sin_max * sin_max / (1.0f + sqrt4(cos2_max));
  const float inv_r = 1.0f / s.radius;
  const V4 axis = to_x * inv_D;
  const DiscPointOf<f4> d = concentric_disc(f4{u[0].x, u[1].x, u[2].x, u[3].x},
                                             f4{u[0].y, u[1].y, u[2].y, u[3].y});
  const f4 omc_t = d.r2 * one_minus_cos;
  const f4 cos_t = 1.0f - omc_t;
  const f4 sin2_t = std_max4(splat4(0.0f), omc_t * (2.0f - omc_t));
  const f4 sin_t = sqrt4(sin2_t);
  const f4 inv_sin_max = D * inv_r;
  const f4 ratio = std_min4(splat4(1.0f), sin_t * inv_sin_max);
  const f4 ratio2 = std_min4(splat4(1.0f), sin2_t * (inv_sin_max * inv_sin_max));
  const f4 cos_l = sqrt4(1.0f - ratio2);
  const f4 q = cos2_max / (cos_t + sin_max * cos_l);
  const f4 cos_a = std_min4(splat4(1.0f), ratio * sin_t + cos_t * cos_l);
  const f4 sin_a = ratio * q;
  // orthonormal_basis(axis, t, b)
  const f4 sign = f4(m4(splat4(1.0f)) | (m4(axis.z) & std::int32_t(0x80000000)));  // copysign
  const f4 a = -1.0f / (sign + axis.z);
  const f4 cb = axis.x * axis.y * a;
  const V4 t{1.0f + sign * axis.x * axis.x * a, sign * cb, -sign * axis.x};
  const V4 b{cb, sign + axis.y * axis.y * a, -axis.y};
  const V4 e = t * d.cos_phi + b * d.sin_phi;
  const V4 normal = axis * cos_a + e * sin_a;
  const V4 point = c + splat4(s.radius) * normal;
  const V4 wi = e * sin_t - axis * cos_t;
  const f4 distance = D * q;
  const f4 pdf = 1.0f / (2.0f * kPi * one_minus_cos);
  const bool plain = !s.emission.two_sided && s.emission.exponent == 0.0f;
  out.normal = normal;
  out.point = point;
  out.wi = wi;
  out.distance = distance;
  out.Le = select(cos_l <= 0.0f, V4{}, splat4(s.emission.radiance));
  out.pdf = pdf;
  for (int k = 0; k < kWidth; ++k) {
    if (inside(s, D2[k]))  // no cone: the scalar code's area fallback
      out.set(k, sample_sphere(s, SphereSampling::SolidAngle, x[k], u[k]));
    else if (!plain)
      set_lane(out.Le, k, emitted_radiance(s.emission, cos_l[k]));
  }
}

SphereSampling effective_sampling(const SphereLuminaire& s, SphereSampling strategy,
                                  const glm::vec3& x) {
  return inside(s, distance2(s, x)) ? SphereSampling::Area : strategy;
}

LightSample sample_sphere(const SphereLuminaire& s, SphereSampling strategy, const glm::vec3& x,
                          glm::vec2 u) {
  const float D2 = distance2(s, x);
  if (inside(s, D2)) strategy = SphereSampling::Area;
  switch (strategy) {
    case SphereSampling::Area: {
      const float z = 1.0f - 2.0f * u.x;
      const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
      const auto [cos_phi, sin_phi] = turn(u.y);
      return area_record(s, x, {r * cos_phi, r * sin_phi, z},
                         1.0f / (4.0f * kPi * s.radius * s.radius));
    }
    case SphereSampling::Visible: {
      // The cap facing x is z = cos(angle from the axis to x) in [r/D, 1]; uniform area on a
      // spherical cap is uniform in z.
      const float D = std::sqrt(D2);
      const glm::vec3 axis = (x - s.center) / D;
      const float cap = 1.0f - s.radius / D;  // the cap's height over r
      const float omz = u.x * cap;  // 1 - z, kept apart: sqrt(1 - z^2) from a float z loses it
      const float z = 1.0f - omz;
      const float r = std::sqrt(std::max(0.0f, omz * (2.0f - omz)));
      return area_record(s, x, about_axis(axis, r, z, u.y), 1.0f / (2.0f * kPi * s.radius * s.radius * cap));
    }
    case SphereSampling::SolidAngle:
      return sample_solid_angle(s, x, u, D2);
  }
  return {};
}

float pdf_sphere(const SphereLuminaire& s, SphereSampling strategy, const glm::vec3& x,
                 const glm::vec3& wi) {
  const float D2 = distance2(s, x);
  if (inside(s, D2)) strategy = SphereSampling::Area;
  if (strategy == SphereSampling::SolidAngle) {
    // A constant density: only whether wi hits matters. From x outside the sphere, it does iff
    // the sphere is ahead (oc . wi < 0) and the line passes within r of the centre: the test
    // intersect_sphere makes, without its square root and division.
    const glm::vec3 oc = x - s.center;
    const float b = glm::dot(oc, wi);
    const glm::vec3 perp = oc - b * wi;
    return b < 0.0f && glm::dot(perp, perp) <= s.radius * s.radius ? cone_pdf(cone(s, D2))
                                                                    : 0.0f;
  }
  const float dist = intersect_sphere(x, wi, s.center, s.radius);
  if (!(dist > 0.0f)) return 0.0f;
  // The first point hit along wi: the one the visible density samples.
  const glm::vec3 nrm = (x + dist * wi - s.center) / s.radius;
  const float cos_l = std::abs(glm::dot(nrm, wi));
  if (!(cos_l > 0.0f)) return 0.0f;
  if (strategy == SphereSampling::Area)
    return dist * dist / (4.0f * kPi * s.radius * s.radius * cos_l);
  const float D = std::sqrt(D2);
  return dist * dist / (2.0f * kPi * s.radius * s.radius * (1.0f - s.radius / D) * cos_l);
}

}  // namespace dl::detail
