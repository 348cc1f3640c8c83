#pragma once
// Sampling a triangular luminaire from a shading point x (internal; reached through LightSet).

#include <directlight/luminaire.h>

#include "light_sample4.h"

namespace dl::detail {

// The directional densities fall back to `area` outside [min, max] solid angle (steradians):
// below it the vertex directions agree to nearly every digit and area sampling is already
// uniform in solid angle to that accuracy; above it x is almost on the triangle, where Arvo's
// construction of the sub-triangle's vertex becomes 0/0 (sin(Omega / 2) and sin(alpha - Omega / 2)
// both vanish as u.x -> 1). x in the triangle's plane has solid angle 0.
inline constexpr double kMinTriangleSolidAngle = 1e-8;
inline constexpr double kMaxTriangleSolidAngle = 6.22;

// The density actually used at x (`auto` resolved, the fallback applied); `omega` receives the solid angle.
TriangleSampling effective_sampling(const TriangleLuminaire& t, TriangleSampling s,
                                    const glm::vec3& x, double* omega = nullptr);
double triangle_solid_angle(const TriangleLuminaire& t, const glm::vec3& x);

// `auto` at a glance: the triangle's centroid (xyz) and the squared distance from it (w) within
// which `auto` samples by solid angle (kAutoSphericalReach longest edges). LightSet keeps one per
// triangle, so that a sample does not recompute them.
glm::vec4 auto_reach(const TriangleLuminaire& t);
// s, with `auto` resolved at x by the triangle's auto_reach.
inline TriangleSampling resolve_auto(const glm::vec4& reach, TriangleSampling s, const glm::vec3& x) {
  if (s != TriangleSampling::Auto) return s;
  const glm::vec3 d = x - glm::vec3(reach);
  return glm::dot(d, d) > reach.w ? TriangleSampling::Area : TriangleSampling::Spherical;
}

// LightSet::can_contribute for a triangle, inline for the loops over many points. The triangle is
// the hull of its vertices: some point is above x's tangent plane iff a vertex is. A one-sided
// triangle faces x iff x is in front of its plane (then all of it faces x).
inline bool can_contribute(const TriangleLuminaire& t, const glm::vec3& x, const glm::vec3& n) {
  const glm::vec3 v[3] = {t.p0, t.p0 + t.e1, t.p0 + t.e2};
  const bool above = glm::dot(v[0] - x, n) > 0 || glm::dot(v[1] - x, n) > 0 || glm::dot(v[2] - x, n) > 0;
  return above && (t.emission.two_sided || glm::dot(x - t.p0, t.normal) > 0);
}

// can_contribute for four points x and normals n in SIMD lanes: the lanes where it holds, as bits
// (lane 0 the lowest), the same answers.
inline int can_contribute4(const TriangleLuminaire& t, const V4& x, const V4& n) {
  const auto above = [&](const glm::vec3& v) { return dot(splat4(v) - x, n) > 0.0f; };
  const m4 lit = above(t.p0) | above(t.p0 + t.e1) | above(t.p0 + t.e2);
  return lanes_set(t.emission.two_sided ? lit : lit & (dot(x - splat4(t.p0), splat4(t.normal)) > 0.0f));
}
// The lanes where resolve_auto(reach, Auto, x) is Spherical, as bits.
inline int auto_spherical4(const glm::vec4& reach, const V4& x) {
  const V4 d = x - splat4(glm::vec3(reach));
  return lanes_set(dot(d, d) > reach.w) ^ 0xf;
}

// `auto` is resolved here (by auto_reach(t)) unless the caller has resolved it.
LightSample sample_triangle(const TriangleLuminaire& t, TriangleSampling s, const glm::vec3& x,
                            glm::vec2 u);
// sample_triangle(t, s[k], x[k], u[k]) for four points at once, `auto` resolved by the caller:
// area and spherical samples in SIMD lanes, the same samples to the bit (tests: TriangleLanes);
// the lanes that need double, and unit-triangle's, by the scalar code.
void sample_triangle4(const TriangleLuminaire& t, const TriangleSampling (&s)[4], const glm::vec3 (&x)[4],
                      const glm::vec2 (&u)[4], LightSample4& out);
// The same with lane k's own triangle t[k] (the union's four choices).
void sample_triangle4(const TriangleLuminaire* const (&t)[4], const TriangleSampling (&s)[4],
                      const glm::vec3 (&x)[4], const glm::vec2 (&u)[4], LightSample4& out);
float pdf_triangle(const TriangleLuminaire& t, TriangleSampling s, const glm::vec3& x,
                   const glm::vec3& wi);

}  // namespace dl::detail
