// Densities on a triangular luminaire (sec. 2 of the paper, and after it):
//   area           p = 1/A, uniform over the triangle;
//   unit-triangle  the paper's "imaginary triangle": the vertices projected to unit distance from
//                  x span a planar triangle Q, sampled uniformly and mapped along its rays onto the
//                  real triangle; close to uniform in solid angle, at a fraction of the cost;
//   spherical      exactly uniform in the solid angle of the spherical triangle (Arvo 1995);
//   auto           spherical close to the triangle, area far from it (resolve, below).
// The directional densities work in float where the triangle subtends a fair solid angle and in
// double elsewhere: the unit directions to the vertices of a small or distant triangle differ
// only in their last float digits.

#include "triangle_sampling.h"

#include "lanes.h"
#include "sampling_math.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <type_traits>

namespace dl::detail {
namespace {

// The triangle seen from x, relative to x, in T = float or double: what the directional densities
// and their fallback test share, computed once per call.
template <typename T>
struct View {
  using V = glm::vec<3, T>;
  V p0;       // p0 - x
  V a, b;     // unit directions to the vertices p0 and p0 + e1
  V ab, ac;   // b - a, c - a: the edges of the imaginary triangle Q
  V n;        // ab x ac, normal to Q with |n| = 2 area_Q
  T triple;   // a . n = a . (b x c), taken from the differences: accurate for tiny triangles
  T den;      // 1 + a.b + a.c + b.c: tan(Omega / 2) = |triple| / den (Van Oosterom &
              // Strackee 1983)
};

template <typename T>
View<T> view(const TriangleLuminaire& t, const glm::vec3& x) {
  using V = glm::vec<3, T>;
  View<T> v;
  v.p0 = V(t.p0) - V(x);
  const V e1(t.e1), e2(t.e2);
  const V p1 = v.p0 + e1, p2 = v.p0 + e2;
  const T l0 = glm::length(v.p0), l1 = glm::length(p1), l2 = glm::length(p2);
  // Reciprocals once: a vector over a scalar is three divisions, and the divider is the
  // bottleneck of this function.
  const T r0 = T(1) / l0, r1 = T(1) / l1, r2 = T(1) / l2;
  v.a = v.p0 * r0;
  v.b = p1 * r1;
  const V c = p2 * r2;
  // b - a = e1 / l1 + p0 (1 / l1 - 1 / l0), with 1 / l1 - 1 / l0 = (l0^2 - l1^2) / (l0 l1 (l0 + l1))
  // and l0^2 - l1^2 = -(2 p0 + e1) . e1: no cancellation however small the triangle looks, so
  // the edges of Q keep float's relative precision (b - a itself would keep only its absolute).
  v.ab = e1 * r1 - v.p0 * (glm::dot(T(2) * v.p0 + e1, e1) * (r0 * r1 / (l0 + l1)));
  v.ac = e2 * r2 - v.p0 * (glm::dot(T(2) * v.p0 + e2, e2) * (r0 * r2 / (l0 + l2)));
  v.n = glm::cross(v.ab, v.ac);
  v.triple = glm::dot(v.a, v.n);
  v.den = T(1) + glm::dot(v.a, v.b) + glm::dot(v.a, c) + glm::dot(v.b, c);
  return v;
}

template <typename T>
T solid_angle(const View<T>& v) {
  if constexpr (std::is_same_v<T, float>) return 2.0f * atan2_nonnegative(std::abs(v.triple), v.den);
  return T(2) * std::atan2(std::abs(v.triple), v.den);
}

// Omega in [lo, hi] without the arctangent: with num = |triple| >= 0, atan2(num, den) >= lo / 2
// iff num >= tan(lo / 2) den, and <= hi / 2 iff num >= tan(pi - hi / 2) (-den). num > 0 sends x
// in the plane (where atan2 gives 0, or pi for den <= 0) and NaN out.
struct SolidAngleRange {
  double tan_half_lo, tan_half_hi_complement;
  SolidAngleRange(double lo, double hi)
      : tan_half_lo(std::tan(0.5 * lo)), tan_half_hi_complement(std::tan(std::numbers::pi - 0.5 * hi)) {}
  template <typename T>
  bool holds(const View<T>& v) const {
    const T num = std::abs(v.triple);
    return num > T(0) && num >= T(tan_half_lo) * v.den && num >= -T(tan_half_hi_complement) * v.den;
  }
};
const SolidAngleRange kDirectional(kMinTriangleSolidAngle, kMaxTriangleSolidAngle);

// Where float carries enough digits: with Q's edges free of cancellation (view), the triple
// product keeps float's relative precision down to tiny triangles. Beyond a hemisphere x is
// close to a large triangle, where Arvo's sub-triangle loses digits as alpha - Omega / 2
// shrinks (and half of it keeps the sub-triangle's angle theta within [0, pi / 2], where
// sincos_quadrant holds). Elsewhere double.
const SolidAngleRange kFloatView(1e-6, std::numbers::pi);

// Calls f with the view in the precision the triangle needs at x (float where kFloatView holds,
// else double), so that a sample and its pdf() always take the same path.
template <typename F>
auto with_view(const TriangleLuminaire& t, const glm::vec3& x, F&& f) {
  const View<float> vf = view<float>(t, x);
  if (kFloatView.holds(vf)) return f(vf);
  return f(view<double>(t, x));
}

// The record of a sample along unit direction w with solid-angle pdf `pdf`: the point where the
// ray from x along w meets the triangle's plane, at the distance along w (not re-measured from
// the rounded point).
template <typename T>
LightSample directional_record(const TriangleLuminaire& t, const glm::vec3& x, const View<T>& v,
                               const glm::vec<3, T>& w, T pdf) {
  using V = glm::vec<3, T>;
  const V n(t.normal);
  const T cos_n = glm::dot(w, n);
  const T dist = glm::dot(v.p0, n) / cos_n;
  LightSample s;
  s.point = glm::vec3(V(x) + dist * w);
  s.wi = glm::vec3(w);
  s.distance = static_cast<float>(std::abs(dist));
  // From the float direction the caller gets: where it is parallel to the plane, nothing is sent.
  const float cos_l = -glm::dot(t.normal, s.wi);
  s.normal = cos_l >= 0.0f ? t.normal : -t.normal;
  if (!(pdf > T(0)) || !std::isfinite(pdf) || cos_l == 0.0f) return s;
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
template <typename T>
LightSample sample_unit_triangle(const TriangleLuminaire& t, const glm::vec3& x, const View<T>& v,
                                 glm::vec2 u) {
  const T su = std::sqrt(T(u.x));
  const glm::vec<3, T> p = v.a + v.ab * (su * (T(1) - T(u.y))) + v.ac * (su * T(u.y));
  const T r = glm::length(p);
  return directional_record(t, x, v, p / r, T(2) * r * r * r / std::abs(v.triple));
}

template <typename T>
float pdf_unit_triangle(const View<T>& v, const glm::vec3& wi) {
  const T c = std::copysign(T(1), v.triple) * glm::dot(v.n, glm::vec<3, T>(wi));
  return c > T(0) ? static_cast<float>(T(2) * v.triple * v.triple / (c * c * c)) : 0.0f;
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
template <typename T>
LightSample sample_spherical(const TriangleLuminaire& t, const glm::vec3& x, const View<T>& v,
                             glm::vec2 u) {
  using V = glm::vec<3, T>;
  const V &A = v.a, &B = v.b;
  const T omega = solid_angle(v);
  // A x (B - A) rather than A x B: the same vector, without the cancellation of tiny triangles.
  const V nab = glm::cross(A, v.ab), nac = glm::cross(A, v.ac);
  const T theta = T(0.5) * T(u.x) * omega;  // in [0, pi / 2] for float (kFloatView)
  T sin_t, cos_t;
  if constexpr (std::is_same_v<T, float>) {
    sincos_quadrant(theta, sin_t, cos_t);
  } else {
    sin_t = std::sin(theta);
    cos_t = std::cos(theta);
  }
  const V apb = A + B;
  const T m = sin_t * T(0.5) * glm::dot(apb, apb);  // 1 + cos c as |A + B|^2 / 2
  // >= 0 but for rounding where alpha - Omega / 2 is tiny (x close to a huge triangle).
  const T d = std::max(T(0), std::abs(v.triple) * cos_t - glm::dot(nab, nac) * sin_t);
  const T mm = m * m * glm::dot(nac, nac);
  // C' - A = (cos b' - 1) A + sin b' (C - (C.A) A) / |n_ac|, with C - (C.A) A = n_ac x A; kept
  // relative to A so that C' - B keeps its digits when the triangle is tiny.
  const V cpa = (T(2) / (d * d + mm)) * ((m * d) * glm::cross(nac, A) - mm * A);
  const V e = cpa - v.ab;  // C' - B
  // 1 - C'.B as |C' - B|^2 / 2, and the tangent at B towards C' as e - (e.B) B = C' - (C'.B) B.
  const T omz = T(u.y) * T(0.5) * glm::dot(e, e);
  const V perp = e - glm::dot(e, B) * B;
  const T perp2 = glm::dot(perp, perp);
  const V w = perp2 > T(0) ? (T(1) - omz) * B + std::sqrt(omz * (T(2) - omz) / perp2) * perp : B;
  return directional_record(t, x, v, w, T(1) / omega);
}

// `auto`: spherical where x is within kAutoSphericalReach longest edges of the triangle's
// centroid, area beyond. Far off, the two densities differ only by the few percent that 1 / d^2
// and cos(theta') vary over the triangle, which is lost in an image's other noise (visibility,
// the pixel's footprint), while the spherical sample costs twice an area one (bench/README.md,
// "The automatic triangle density"); close up, area sampling's variance grows without bound.
constexpr float kAutoSphericalReach = 3.0f;

TriangleSampling resolve(const TriangleLuminaire& t, TriangleSampling s, const glm::vec3& x) {
  return s == TriangleSampling::Auto ? resolve_auto(auto_reach(t), s, x) : s;
}

// --- Four points at once: the float paths above, line by line, a lane per point.

// The triangles of the four lanes: one luminaire's (per-light), or four (the union's choices).
struct Triangles4 {
  const TriangleLuminaire* t[kWidth];
  V4 p0, e1, e2, normal, radiance;
  f4 area;
  bool plain;  // every lane's emission is one-sided and uniform: radiance is its Le
};

Triangles4 lanes_of(const TriangleLuminaire* const (&t)[kWidth]) {
  Triangles4 q;
  glm::vec3 p0[kWidth], e1[kWidth], e2[kWidth], normal[kWidth], radiance[kWidth];
  q.plain = true;
  for (int k = 0; k < kWidth; ++k) {
    q.t[k] = t[k];
    p0[k] = t[k]->p0, e1[k] = t[k]->e1, e2[k] = t[k]->e2, normal[k] = t[k]->normal;
    radiance[k] = t[k]->emission.radiance;
    q.area[k] = t[k]->area;
    q.plain = q.plain && !t[k]->emission.two_sided && t[k]->emission.exponent == 0.0f;
  }
  q.p0 = gather4(p0), q.e1 = gather4(e1), q.e2 = gather4(e2), q.normal = gather4(normal);
  q.radiance = gather4(radiance);
  return q;
}

[[gnu::always_inline]] inline Triangles4 lanes_of(const TriangleLuminaire& t) {
  Triangles4 q;
  for (int k = 0; k < kWidth; ++k) q.t[k] = &t;
  q.p0 = splat4(t.p0), q.e1 = splat4(t.e1), q.e2 = splat4(t.e2), q.normal = splat4(t.normal);
  q.radiance = splat4(t.emission.radiance);
  q.area = splat4(t.area);
  q.plain = !t.emission.two_sided && t.emission.exponent == 0.0f;
  return q;
}

struct View4 {
  V4 p0, a, b, ab, ac, n;
  f4 triple, den;
};

[[gnu::always_inline]] inline View4 view4(const Triangles4& t, const V4& x) {
  View4 v;
  v.p0 = t.p0 - x;
  const V4 &e1 = t.e1, &e2 = t.e2;
  const V4 p1 = v.p0 + e1, p2 = v.p0 + e2;
  const f4 l0 = sqrt4(dot(v.p0, v.p0)), l1 = sqrt4(dot(p1, p1)), l2 = sqrt4(dot(p2, p2));
  const f4 r0 = 1.0f / l0, r1 = 1.0f / l1, r2 = 1.0f / l2;
  v.a = v.p0 * r0;
  v.b = p1 * r1;
  const V4 c = p2 * r2;
  v.ab = e1 * r1 - v.p0 * (dot(splat4(2.0f) * v.p0 + e1, e1) * (r0 * r1 / (l0 + l1)));
  v.ac = e2 * r2 - v.p0 * (dot(splat4(2.0f) * v.p0 + e2, e2) * (r0 * r2 / (l0 + l2)));
  v.n = cross(v.ab, v.ac);
  v.triple = dot(v.a, v.n);
  v.den = 1.0f + dot(v.a, v.b) + dot(v.a, c) + dot(v.b, c);
  return v;
}

// SolidAngleRange::holds, lane by lane.
m4 holds4(const SolidAngleRange& range, const View4& v) {
  const f4 num = abs4(v.triple);
  return (num > 0.0f) & (num >= float(range.tan_half_lo) * v.den) &
         (num >= -float(range.tan_half_hi_complement) * v.den);
}

// sample_spherical<float> and its directional_record, the lanes' results as float vectors.
struct Directional4 {
  V4 point, wi;
  f4 distance, cos_l, pdf;
};
[[gnu::always_inline]] inline Directional4 sample_spherical4(const Triangles4& t, const V4& x,
                                                            const View4& v, f4 ux, f4 uy) {
  const V4 &A = v.a, &B = v.b;
  const f4 omega = 2.0f * atan2_nonnegative(abs4(v.triple), v.den);
  const V4 nab = cross(A, v.ab), nac = cross(A, v.ac);
  const f4 theta = 0.5f * ux * omega;
  f4 sin_t, cos_t;
  sincos_quadrant(theta, sin_t, cos_t);
  const V4 apb = A + B;
  const f4 m = sin_t * 0.5f * dot(apb, apb);
  const f4 d = std_max4(splat4(0.0f), abs4(v.triple) * cos_t - dot(nab, nac) * sin_t);
  const f4 mm = m * m * dot(nac, nac);
  const V4 cpa = (2.0f / (d * d + mm)) * ((m * d) * cross(nac, A) - mm * A);
  const V4 e = cpa - v.ab;
  const f4 omz = uy * 0.5f * dot(e, e);
  const V4 perp = e - dot(e, B) * B;
  const f4 perp2 = dot(perp, perp);
  const f4 along = 1.0f - omz, across = sqrt4(omz * (2.0f - omz) / perp2);
  const m4 bent = perp2 > 0.0f;
  const V4 w{bent ? along * B.x + across * perp.x : B.x, bent ? along * B.y + across * perp.y : B.y,
             bent ? along * B.z + across * perp.z : B.z};
  // directional_record
  const V4& n = t.normal;
  const f4 cos_n = dot(w, n);
  const f4 dist = dot(v.p0, n) / cos_n;
  Directional4 r;
  r.point = x + dist * w;
  r.wi = w;
  r.distance = abs4(dist);
  r.cos_l = -dot(n, w);
  r.pdf = 1.0f / omega;
  return r;
}

// sample_area.
struct Area4 {
  V4 point, wi;
  f4 dist2, distance, cos_l;
};
[[gnu::always_inline]] inline Area4 sample_area4(const Triangles4& t, const V4& x, f4 ux, f4 uy) {
  const f4 su = sqrt4(ux);
  Area4 r;
  r.point = t.p0 + t.e1 * (su * (1.0f - uy)) + t.e2 * (su * uy);
  const V4 d = r.point - x;
  r.dist2 = dot(d, d);
  r.distance = sqrt4(r.dist2);
  r.wi = {d.x / r.distance, d.y / r.distance, d.z / r.distance};
  r.cos_l = -dot(t.normal, r.wi);
  return r;
}

// sample_triangle(*t.t[k], s[k], x[k], u[k]) for the four lanes. Inlined into each caller, with
// the steps above: one triangle's fields stay splatted in registers (called, they went through
// memory: 1.03x the instructions of the samples on cornell2).
[[gnu::always_inline]] inline void sample_lanes(const Triangles4& t, const TriangleSampling (&s)[4],
                                                const glm::vec3 (&x)[4], const glm::vec2 (&u)[4],
                                                LightSample4& out) {
  const V4 xs = gather4(x);
  const f4 ux{u[0].x, u[1].x, u[2].x, u[3].x}, uy{u[0].y, u[1].y, u[2].y, u[3].y};
  int spherical = 0, area = 0;  // lanes as bits
  for (int k = 0; k < kWidth; ++k) {
    spherical |= (s[k] == TriangleSampling::Spherical) << k;
    area |= (s[k] == TriangleSampling::Area) << k;
  }
  int scalar = ~(spherical | area) & 0xf;  // unit-triangle, and the double view's lanes
  // What directional_record and sample_area do once the point is drawn, in the lanes `bits`:
  // `carries` is where the pdf stands (cos_l != 0 is added here). Lanes of other kinds are kept
  // as they are, unless these are all four lanes (then `out` may be unset).
  const auto record = [&](int bits, const V4& point, const V4& wi, f4 distance, f4 cos_l, f4 pdf, m4 carries) {
    carries &= cos_l != 0.0f;
    V4 Le = select(cos_l <= 0.0f, V4{}, t.radiance);
    if (!t.plain)
      for (int k = 0; k < kWidth; ++k)
        if (bits >> k & 1) set_lane(Le, k, emitted_radiance(t.t[k]->emission, cos_l[k]));
    LightSample4 r;
    r.point = point;
    r.wi = wi;
    r.distance = distance;
    r.normal = select(cos_l >= 0.0f, t.normal, -t.normal);
    r.Le = select(carries, Le, V4{});
    r.pdf = carries ? pdf : splat4(0.0f);
    if (bits == 0xf) {
      out = r;
      return;
    }
    const m4 take = lanes_mask(bits);
    out.point = select(take, r.point, out.point);
    out.wi = select(take, r.wi, out.wi);
    out.distance = take ? r.distance : out.distance;
    out.normal = select(take, r.normal, out.normal);
    out.Le = select(take, r.Le, out.Le);
    out.pdf = take ? r.pdf : out.pdf;
  };
  const auto mixed = [&] { return spherical != 0xf && area != 0xf; };  // lanes of more than one kind
  if (spherical) {
    const View4 v = view4(t, xs);
    const int in_float = lanes_set(holds4(kFloatView, v));
    const int directional = lanes_set(holds4(kDirectional, v));
    scalar |= spherical & ~in_float;
    area |= spherical & in_float & ~directional;  // sample_triangle's fallback
    spherical &= in_float & directional;
    if (mixed()) out = LightSample4{};
    if (spherical) {
      const Directional4 d = sample_spherical4(t, xs, v, ux, uy);
      const f4 inf = splat4(std::numeric_limits<float>::infinity());
      record(spherical, d.point, d.wi, d.distance, d.cos_l, d.pdf, (d.pdf > 0.0f) & (d.pdf < inf));
    }
  } else if (mixed()) {
    out = LightSample4{};
  }
  if (area) {
    const Area4 a = sample_area4(t, xs, ux, uy);
    // x on the luminaire (dist2 0): nothing to carry, and only the point kept.
    const m4 apart = a.dist2 > 0.0f;
    record(area, a.point, select(apart, a.wi, V4{}), apart ? a.distance : splat4(0.0f), a.cos_l,
           a.dist2 / (t.area * abs4(a.cos_l)), apart);
    out.normal = select(lanes_mask(area) & ~apart, V4{}, out.normal);
  }
  for (int k = 0; k < kWidth; ++k)
    if (scalar >> k & 1) out.set(k, sample_triangle(*t.t[k], s[k], x[k], u[k]));
}

}  // namespace

void sample_triangle4(const TriangleLuminaire& t, const TriangleSampling (&s)[4], const glm::vec3 (&x)[4],
                      const glm::vec2 (&u)[4], LightSample4& out) {
  sample_lanes(lanes_of(t), s, x, u, out);
}

void sample_triangle4(const TriangleLuminaire* const (&t)[4], const TriangleSampling (&s)[4],
                      const glm::vec3 (&x)[4], const glm::vec2 (&u)[4], LightSample4& out) {
  sample_lanes(lanes_of(t), s, x, u, out);
}

glm::vec4 auto_reach(const TriangleLuminaire& t) {
  const glm::vec3 e3 = t.e2 - t.e1;
  const float edge2 = std::max({glm::dot(t.e1, t.e1), glm::dot(t.e2, t.e2), glm::dot(e3, e3)});
  return {t.p0 + (t.e1 + t.e2) * (1.0f / 3.0f), kAutoSphericalReach * kAutoSphericalReach * edge2};
}

double triangle_solid_angle(const TriangleLuminaire& t, const glm::vec3& x) {
  return solid_angle(view<double>(t, x));
}

TriangleSampling effective_sampling(const TriangleLuminaire& t, TriangleSampling s,
                                    const glm::vec3& x, double* omega) {
  s = resolve(t, s, x);
  if (s == TriangleSampling::Area) return s;
  return with_view(t, x, [&](const auto& v) {
    if (omega) *omega = double(solid_angle(v));
    return kDirectional.holds(v) ? s : TriangleSampling::Area;
  });
}

LightSample sample_triangle(const TriangleLuminaire& t, TriangleSampling strategy,
                            const glm::vec3& x, glm::vec2 u) {
  strategy = resolve(t, strategy, x);
  if (strategy == TriangleSampling::Area) return sample_area(t, x, u);
  return with_view(t, x, [&](const auto& v) {
    if (!kDirectional.holds(v)) return sample_area(t, x, u);
    return strategy == TriangleSampling::UnitTriangle ? sample_unit_triangle(t, x, v, u)
                                                      : sample_spherical(t, x, v, u);
  });
}

float pdf_triangle(const TriangleLuminaire& t, TriangleSampling strategy, const glm::vec3& x,
                   const glm::vec3& wi) {
  const float dist = intersect_triangle(x, wi, t.p0, t.e1, t.e2);
  if (!(dist > 0.0f)) return 0.0f;
  const auto area = [&] {
    const float cos_l = std::abs(glm::dot(t.normal, wi));
    return cos_l > 0.0f ? dist * dist / (t.area * cos_l) : 0.0f;
  };
  strategy = resolve(t, strategy, x);
  if (strategy == TriangleSampling::Area) return area();
  return with_view(t, x, [&](const auto& v) {
    if (!kDirectional.holds(v)) return area();
    return strategy == TriangleSampling::UnitTriangle ? pdf_unit_triangle(v, wi)
                                                      : static_cast<float>(1 / solid_angle(v));
  });
}

}  // namespace dl::detail
