// Densities on a triangular luminaire (sec. 2 of the paper, and after it):
//   area           p = 1/A, uniform over the triangle;
//   unit-triangle  the paper's "imaginary triangle": the vertices projected to unit distance from
//                  x span a planar triangle Q, sampled uniformly and mapped along its rays onto the
//                  real triangle; close to uniform in solid angle, at a fraction of the cost;
//   spherical      exactly uniform in the solid angle of the spherical triangle (Arvo 1995).
// The directional densities work in double precision: the unit directions to the vertices of a
// small or distant triangle differ only in their last float digits.

#include "triangle_sampling.h"

#include "sampling_math.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace dl::detail {
namespace {

using glm::dvec3;

// The triangle seen from x, relative to x: what the directional densities and their fallback
// test share, computed once per call.
struct View {
  dvec3 p0;       // p0 - x
  dvec3 a, b;     // unit directions to the vertices p0 and p0 + e1
  dvec3 ab, ac;   // b - a, c - a: the edges of the imaginary triangle Q
  dvec3 n;        // ab x ac, normal to Q with |n| = 2 area_Q
  double triple;  // a . n = a . (b x c), taken from the differences: accurate for tiny triangles
  double den;     // 1 + a.b + a.c + b.c: tan(Omega / 2) = |triple| / den (Van Oosterom &
                  // Strackee 1983)
};

View view(const TriangleLuminaire& t, const glm::vec3& x) {
  View v;
  v.p0 = dvec3(t.p0) - dvec3(x);
  v.a = glm::normalize(v.p0);
  v.b = glm::normalize(v.p0 + dvec3(t.e1));
  const dvec3 c = glm::normalize(v.p0 + dvec3(t.e2));
  v.ab = v.b - v.a;
  v.ac = c - v.a;
  v.n = glm::cross(v.ab, v.ac);
  v.triple = glm::dot(v.a, v.n);
  v.den = 1.0 + glm::dot(v.a, v.b) + glm::dot(v.a, c) + glm::dot(v.b, c);
  return v;
}

double solid_angle(const View& v) {
  return 2.0 * std::atan2(std::abs(v.triple), v.den);
}

// Omega in [kMin, kMax] without the arctangent: with num = |triple| >= 0, atan2(num, den) >=
// kMin / 2 iff num >= tan(kMin / 2) den, and <= kMax / 2 iff num >= tan(pi - kMax / 2) (-den).
// num > 0 sends x in the plane (where atan2 gives 0, or pi for den <= 0) and NaN to area.
const double kTanHalfMin = std::tan(0.5 * kMinTriangleSolidAngle);
const double kTanHalfMaxComplement = std::tan(std::numbers::pi - 0.5 * kMaxTriangleSolidAngle);

bool directional(const View& v) {
  const double num = std::abs(v.triple);
  return num > 0.0 && num >= kTanHalfMin * v.den && num >= -kTanHalfMaxComplement * v.den;
}

// The record of a sample along unit direction w with solid-angle pdf `pdf`: the point where the
// ray from x along w meets the triangle's plane, at the distance along w (not re-measured from
// the rounded point).
LightSample directional_record(const TriangleLuminaire& t, const glm::vec3& x, const View& v,
                               const dvec3& w, double pdf) {
  const dvec3 n(t.normal);
  const double cos_n = glm::dot(w, n);
  const double dist = glm::dot(v.p0, n) / cos_n;
  LightSample s;
  s.point = glm::vec3(dvec3(x) + dist * w);
  s.wi = glm::vec3(w);
  s.distance = static_cast<float>(std::abs(dist));
  // From the float direction the caller gets: where it is parallel to the plane, nothing is sent.
  const float cos_l = -glm::dot(t.normal, s.wi);
  s.normal = cos_l >= 0.0f ? t.normal : -t.normal;
  if (!(pdf > 0.0) || !std::isfinite(pdf) || cos_l == 0.0f) return s;
  s.Le = emitted_radiance(t.emission, cos_l);
  s.pdf = static_cast<float>(pdf);
  return s;
}

LightSample sample_area(const TriangleLuminaire& t, const glm::vec3& x, glm::vec2 u) {
  const float su = std::sqrt(u.x);
  const glm::vec3 p = t.p0 + t.e1 * (su * (1.0f - u.y)) + t.e2 * (su * u.y);
  LightSample s;
  s.point = p;
  const glm::vec3 d = p - x;
  const float dist2 = glm::dot(d, d);
  if (!(dist2 > 0.0f)) return s;  // x on the luminaire: nothing to carry
  s.distance = std::sqrt(dist2);
  s.wi = d / s.distance;
  const float cos_l = -glm::dot(t.normal, s.wi);
  s.normal = cos_l >= 0.0f ? t.normal : -t.normal;
  if (cos_l == 0.0f) return s;
  s.Le = emitted_radiance(t.emission, cos_l);
  s.pdf = dist2 / (t.area * std::abs(cos_l));  // 1/A converted: d^2 / (A |cos theta'|)
  return s;
}

// The imaginary triangle Q, uniform in area (1 / area_Q), in solid angle: r^2 / (area_Q cos),
// cos = h / r to Q's normal, h = |triple| / |n| the distance of Q's plane from x. With
// area_Q = |n| / 2 no length is needed: the pdf is 2 r^3 / |triple| at a point of Q r from x,
// and 2 triple^2 / (n . w)^3 along a direction w (n oriented away from x).
LightSample sample_unit_triangle(const TriangleLuminaire& t, const glm::vec3& x, const View& v,
                                 glm::vec2 u) {
  const double su = std::sqrt(double(u.x));
  const dvec3 p = v.a + v.ab * (su * (1.0 - double(u.y))) + v.ac * (su * double(u.y));
  const double r = glm::length(p);
  return directional_record(t, x, v, p / r, 2.0 * r * r * r / std::abs(v.triple));
}

float pdf_unit_triangle(const View& v, const glm::vec3& wi) {
  const double c = std::copysign(1.0, v.triple) * glm::dot(v.n, dvec3(wi));
  return c > 0 ? static_cast<float>(2.0 * v.triple * v.triple / (c * c * c)) : 0.0f;
}

// Arvo (1995), "Stratified sampling of spherical triangles": u.x picks the sub-triangle A B C' of
// area u.x Omega, C' on the arc from A to C; u.y a point on the arc from B to C', uniform in
// 1 - cos of its angle from B. Arvo's solution for C' is written here in closed form: the
// spherical excess E of a triangle with sides b, c and included angle alpha satisfies
//   tan(E / 2) = tan(b / 2) tan(c / 2) sin(alpha) / (1 + tan(b / 2) tan(c / 2) cos(alpha)),
// which for E = u.x Omega = 2 theta gives the side b' = |A C'| as
//   tan(b' / 2) = sin(theta) (1 + cos c) / (sin c sin(alpha - theta)),
// and alpha - theta > 0 (alpha - Omega / 2 = (pi + alpha - beta - gamma) / 2). With
// n_ab = A x B, n_ac = A x C (|n_ab| = sin c), |n_ab| |n_ac| sin(alpha) = |triple| and
// |n_ab| |n_ac| cos(alpha) = n_ab . n_ac, tan(b' / 2) = m |n_ac| / d with
// m = sin(theta) (1 + cos c) and d = |triple| cos(theta) - (n_ab . n_ac) sin(theta). cos b' and
// sin b' are rational in it, so C' costs one sincos and no inverse trigonometric function, square
// root or normalization.
LightSample sample_spherical(const TriangleLuminaire& t, const glm::vec3& x, const View& v,
                             glm::vec2 u, double omega) {
  const dvec3 &A = v.a, &B = v.b;
  // A x (B - A) rather than A x B: the same vector, without the cancellation of tiny triangles.
  const dvec3 nab = glm::cross(A, v.ab), nac = glm::cross(A, v.ac);
  const double theta = 0.5 * double(u.x) * omega;
  const double sin_t = std::sin(theta), cos_t = std::cos(theta);
  const dvec3 apb = A + B;
  const double m = sin_t * 0.5 * glm::dot(apb, apb);  // 1 + cos c as |A + B|^2 / 2
  // >= 0 but for rounding where alpha - Omega / 2 is tiny (x close to a huge triangle).
  const double d = std::max(0.0, std::abs(v.triple) * cos_t - glm::dot(nab, nac) * sin_t);
  const double mm = m * m * glm::dot(nac, nac);
  // C' - A = (cos b' - 1) A + sin b' (C - (C.A) A) / |n_ac|, with C - (C.A) A = n_ac x A; kept
  // relative to A so that C' - B keeps its digits when the triangle is tiny.
  const dvec3 cpa = (2.0 / (d * d + mm)) * ((m * d) * glm::cross(nac, A) - mm * A);
  const dvec3 e = cpa - v.ab;  // C' - B
  // 1 - C'.B as |C' - B|^2 / 2, and the tangent at B towards C' as e - (e.B) B = C' - (C'.B) B.
  const double omz = double(u.y) * 0.5 * glm::dot(e, e);
  const dvec3 perp = e - glm::dot(e, B) * B;
  const double perp2 = glm::dot(perp, perp);
  const dvec3 w = perp2 > 0 ? (1.0 - omz) * B + std::sqrt(omz * (2.0 - omz) / perp2) * perp : B;
  return directional_record(t, x, v, w, 1.0 / omega);
}

}  // namespace

double triangle_solid_angle(const TriangleLuminaire& t, const glm::vec3& x) {
  return solid_angle(view(t, x));
}

TriangleSampling effective_sampling(const TriangleLuminaire& t, TriangleSampling s,
                                    const glm::vec3& x, double* omega) {
  if (s == TriangleSampling::Area) return s;
  const View v = view(t, x);
  if (omega) *omega = solid_angle(v);
  return directional(v) ? s : TriangleSampling::Area;
}

LightSample sample_triangle(const TriangleLuminaire& t, TriangleSampling strategy,
                            const glm::vec3& x, glm::vec2 u) {
  if (strategy != TriangleSampling::Area) {
    const View v = view(t, x);
    if (directional(v)) {
      return strategy == TriangleSampling::UnitTriangle
                 ? sample_unit_triangle(t, x, v, u)
                 : sample_spherical(t, x, v, u, solid_angle(v));
    }
  }
  return sample_area(t, x, u);
}

float pdf_triangle(const TriangleLuminaire& t, TriangleSampling strategy, const glm::vec3& x,
                   const glm::vec3& wi) {
  const float dist = intersect_triangle(x, wi, t.p0, t.e1, t.e2);
  if (!(dist > 0.0f)) return 0.0f;
  if (strategy != TriangleSampling::Area) {
    const View v = view(t, x);
    if (directional(v)) {
      return strategy == TriangleSampling::UnitTriangle
                 ? pdf_unit_triangle(v, wi)
                 : static_cast<float>(1.0 / solid_angle(v));
    }
  }
  const float cos_l = std::abs(glm::dot(t.normal, wi));
  return cos_l > 0.0f ? dist * dist / (t.area * cos_l) : 0.0f;
}

}  // namespace dl::detail
