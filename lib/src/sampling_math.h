#pragma once
// Small geometric helpers shared by the sampling code (internal).

#include "lanes.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace dl::detail {

inline constexpr float kPi = std::numbers::pi_v<float>;

// The SplitMix64 finalizer: a bijective 64-bit mix, for seeding and for hashing to random numbers.
inline std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Rec. 709 luminance of linear RGB: the scalar the alpha strategies and the fit weigh by.
inline float luminance(const glm::vec3& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

// An orthonormal basis (t, b) completing the unit vector n (Duff et al. 2017, branchless).
inline void orthonormal_basis(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float c = n.x * n.y * a;
  t = {1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x};
  b = {c, sign + n.y * n.y * a, -n.y};
}

// |x|: float, or lanes of floats (lanes.h), for the templates below.
inline float magnitude(float x) { return std::abs(x); }
inline f4 magnitude(f4 x) { return abs4(x); }

// atan2(y, x) for y >= 0 in float, within 2.1e-7 relative: atan(a) = a P(a^2) on [0, 1], a
// least-squares fit of degree 7 in a^2 on Chebyshev nodes, and the reflections about pi/4 and
// pi/2. A third of atan2f's time, and what the spherical triangle needs (its solid angle). T:
// float, or lanes of floats (each the same float; `?:` picks lane by lane).
template <typename T>
inline T atan2_nonnegative(T y, T x) {
  const T ax = magnitude(x);
  const auto steep = y > ax;
  const T a = steep ? ax / y : (ax > 0.0f ? y / ax : T{});
  const T s = a * a;
  T r = T{} - 0.004781307652592659f;
  r = r * s + 0.024560321122407913f;
  r = r * s - 0.059909507632255554f;
  r = r * s + 0.09943124651908875f;
  r = r * s - 0.14029568433761597f;
  r = r * s + 0.1997140645980835f;
  r = r * s - 0.3333209753036499f;
  r = (r * s + 0.9999999403953552f) * a;
  r = steep ? 0.5f * kPi - r : r;
  return x < 0.0f ? kPi - r : r;
}

// sin and cos of t in [0, pi/2] in float: sin within 1.4e-7 relative (odd, so tiny angles keep
// their digits), cos within 1.2e-7 absolute; fits as for atan2_nonnegative. T: float, or lanes
// of floats (lanes.h), each the same float.
template <typename T>
inline void sincos_quadrant(T t, T& sin_t, T& cos_t) {
  const T s = t * t;
  T p = T{} - 2.3889928257858628e-08f;  // T{}: 0 in every lane
  p = p * s + 2.7525313726073364e-06f;
  p = p * s - 0.0001984086266020313f;
  p = p * s + 0.008333330973982811f;
  p = p * s - 0.1666666716337204f;
  sin_t = (p * s + 1.0f) * t;
  T q = T{} + 1.9907957504727847e-09f;
  q = q * s - 2.75247032277548e-07f;
  q = q * s + 2.4801040126476437e-05f;
  q = q * s - 0.0013888884568586946f;
  q = q * s + 0.0416666679084301f;
  q = q * s - 0.5f;
  cos_t = q * s + 1.0f;
}

// cos and sin of 2 pi u for u in [0, 1), to the accuracy of sincos_quadrant: the quarter turn
// of u, then that quadrant's angle. Twice as fast as std::cos and std::sin together, and what
// every azimuth of the samplers needs.
inline void sincos_turn(float u, float& cos_phi, float& sin_phi) {
  const float quarters = 4.0f * u;
  const int q = std::min(3, static_cast<int>(quarters));
  float s, c;
  sincos_quadrant((quarters - static_cast<float>(q)) * (0.5f * kPi), s, c);
  // A quarter turn maps (c, s) to (-s, c).
  cos_phi = q == 0 ? c : q == 1 ? -s : q == 2 ? -c : s;
  sin_phi = q == 0 ? s : q == 1 ? c : q == 2 ? -s : -c;
}

// The unit direction at polar angle theta (given as its sin and cos) from unit `axis`, at the
// azimuth whose cos and sin are given: what every sampler of a cone, lobe or hemisphere ends with.
inline glm::vec3 about_axis(const glm::vec3& axis, float sin_t, float cos_t, float cos_phi, float sin_phi) {
  glm::vec3 t, b;
  orthonormal_basis(axis, t, b);
  return glm::normalize(t * (sin_t * cos_phi) + b * (sin_t * sin_phi) + axis * cos_t);
}
// ... at azimuth 2 pi u.
inline glm::vec3 about_axis(const glm::vec3& axis, float sin_t, float cos_t, float u) {
  float cos_phi, sin_phi;
  sincos_turn(u, cos_phi, sin_phi);
  return about_axis(axis, sin_t, cos_t, cos_phi, sin_phi);
}

// A point of the unit disc for u in [0, 1)^2 by Shirley & Chiu's concentric map (1997), as its
// squared radius (uniform in [0, 1), like u.x) and the cos and sin of its azimuth. The map is
// uniform and Lipschitz, and takes the square's strata to strata of the disc of bounded aspect
// ratio; the polar map (u.x to r^2, u.y to the azimuth) has r = sqrt(u.x), whose derivative is
// unbounded at the centre, and squeezes the strata there into slivers. With Sobol points, a
// smooth integrand over the disc (the receiver's cosine across a sphere's cone) errs 0.22-0.50x
// as much (tests: ConcentricDisc), and the images of the cones that use it are quieter
// (bench/README.md, "The cones' concentric map").
// T: float, or lanes of floats (lanes.h), each the same float.
template <typename T>
struct DiscPointOf {
  T r2, cos_phi, sin_phi;
};
using DiscPoint = DiscPointOf<float>;
template <typename T>
inline DiscPointOf<T> concentric_disc(T ux, T uy) {
  const T a = 2.0f * ux - 1.0f, b = 2.0f * uy - 1.0f;
  // On the square's concentric rings, |r| = max(|a|, |b|); the other coordinate over r gives the
  // azimuth within the ring's quarter: pi/4 ratio from the a axis where |a| wins, from the b axis
  // where |b| does (sin and cos swapped); r < 0 turns both by half a turn.
  const auto wide = magnitude(a) > magnitude(b);
  const T r = wide ? a : b;
  const T ratio = r != 0.0f ? (wide ? b : a) / r : T{};  // in [-1, 1]
  T s, c;
  sincos_quadrant(0.25f * kPi * ratio, s, c);  // odd and even polynomials: any sign of the angle
  const T sign = r < 0.0f ? T{} - 1.0f : T{} + 1.0f;
  return {r * r, sign * (wide ? c : s), sign * (wide ? s : c)};
}
inline DiscPoint concentric_disc(glm::vec2 u) { return concentric_disc(u.x, u.y); }

// A direction of the cone about unit `axis` whose half angle has 1 - cos = `one_minus_cos`,
// uniform in solid angle: the concentric disc's point, r^2 taken to 1 - cos theta. (1 - cos is
// passed, not cos: for the sun's 0.27 degrees it is 1e-5, which 1 - cos in float would get wrong
// by a percent. For the same reason sin is computed from 1 - cos: from cos_t in float it would
// take some 180 values, the first 0 for r^2 < 0.003.)
inline glm::vec3 sample_cone(const glm::vec3& axis, float one_minus_cos, glm::vec2 u) {
  const DiscPoint d = concentric_disc(u);
  const float omc_t = d.r2 * one_minus_cos;
  const float cos_t = 1.0f - omc_t;
  const float sin_t = std::sqrt(std::max(0.0f, omc_t * (2.0f - omc_t)));
  return about_axis(axis, sin_t, cos_t, d.cos_phi, d.sin_phi);
}

// sample_cone for four numbers at once: lane by lane the same directions (tests: SunLanes).
inline V4 sample_cone4(const glm::vec3& axis, float one_minus_cos, f4 ux, f4 uy) {
  const DiscPointOf<f4> d = concentric_disc(ux, uy);
  const f4 omc_t = d.r2 * one_minus_cos;
  const f4 cos_t = 1.0f - omc_t;
  const f4 sin_t = sqrt4(std_max4(splat4(0.0f), omc_t * (2.0f - omc_t)));
  glm::vec3 t, b;
  orthonormal_basis(axis, t, b);
  // about_axis: glm::normalize is v * (1 / sqrt(v . v)).
  const V4 v = splat4(t) * (sin_t * d.cos_phi) + splat4(b) * (sin_t * d.sin_phi) + splat4(axis) * cos_t;
  return v * (1.0f / sqrt4(dot(v, v)));
}

// Ray-triangle intersection (Moller-Trumbore); returns t > 0 or a negative value on a miss.
inline float intersect_triangle(const glm::vec3& o, const glm::vec3& d, const glm::vec3& p0,
                                const glm::vec3& e1, const glm::vec3& e2) {
  const glm::vec3 p = glm::cross(d, e2);
  const float det = glm::dot(e1, p);
  if (det == 0.0f) return -1.0f;
  const float inv = 1.0f / det;
  const glm::vec3 s = o - p0;
  const float u = glm::dot(s, p) * inv;
  if (u < 0.0f || u > 1.0f) return -1.0f;
  const glm::vec3 q = glm::cross(s, e1);
  const float v = glm::dot(d, q) * inv;
  if (v < 0.0f || u + v > 1.0f) return -1.0f;
  return glm::dot(e2, q) * inv;
}

// Nearest t > 0 where o + t d (unit d) meets the sphere, or a negative value on a miss.
inline float intersect_sphere(const glm::vec3& o, const glm::vec3& d, const glm::vec3& c, float r) {
  const glm::vec3 oc = o - c;
  const float b = glm::dot(oc, d);
  // The discriminant in the numerically stable form |oc - (oc.d) d|^2 (pbrt-v4's trick).
  const glm::vec3 perp = oc - b * d;
  const float disc = r * r - glm::dot(perp, perp);
  if (disc < 0.0f) return -1.0f;
  const float s = std::sqrt(disc);
  const float q = b > 0.0f ? -b - s : -b + s;
  const float c0 = glm::dot(oc, oc) - r * r;
  float t0 = c0 / q, t1 = q;
  if (t0 > t1) std::swap(t0, t1);
  return t0 > 0.0f ? t0 : t1;
}

}  // namespace dl::detail
