// Statistical tests of the luminaire densities, never by eye. For every density of every
// luminaire kind (triangles: area, unit-triangle, spherical; spheres: area, visible, solid-angle;
// the sun as a cone and as a delta direction), in ordinary and near-degenerate configurations:
//   1. the pdf integrates to one over the directions it covers (quadrature over a chart);
//   2. the pdf returned with a sample equals pdf() queried along that sample's direction;
//   3. the sampled directions fit the pdf: a chi-square test, Sidak-corrected over all of them;
//   4. Monte Carlo irradiance agrees with closed forms within 4 standard errors (Lambert's polygon
//      formula, pi L sin^2 cos for a sphere, direct integration for cos^m emitters), and power()
//      with the integral of the emitted radiance;
//   5. can_contribute agrees with a brute-force reference on random configurations.
// Everything is seeded: a correct implementation passes deterministically.

#include <directlight/luminaire.h>
#include <directlight/rng.h>

#include "sampling_math.h"
#include "sphere_sampling.h"
#include "test_support.h"
#include "triangle_sampling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace dl {
// gtest prints the densities of the parameterized tests by name (found by ADL).
void PrintTo(TriangleSampling s, std::ostream* os) {
  *os << to_string(s);
}
void PrintTo(SphereSampling s, std::ostream* os) {
  *os << to_string(s);
}
}  // namespace dl

namespace {

using dl::LightSet;
using dltest::chi_square_p_value;
using glm::dvec3;
using glm::vec3;

constexpr double kPi = std::numbers::pi;
constexpr float kRadiance = 1.5f;

dvec3 d3(const vec3& v) {
  return dvec3(v);
}

// An orthonormal basis (t, b) completing unit n (Duff et al. 2017), in double.
void basis(const dvec3& n, dvec3& t, dvec3& b) {
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double c = n.x * n.y * a;
  t = {1.0 + sign * n.x * n.x * a, sign * c, -sign * n.x};
  b = {c, sign + n.y * n.y * a, -n.y};
}

bool finite(const vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

bool finite(const dl::LightSample& s) {
  return finite(s.point) && finite(s.normal) && finite(s.wi) && finite(s.Le) &&
         std::isfinite(s.pdf) && s.pdf >= 0 && !std::isnan(s.distance);
}

dl::Emission emission(float exponent = 0.0f, bool two_sided = false) {
  dl::Emission e;
  e.radiance = vec3(kRadiance);
  e.exponent = exponent;
  e.two_sided = two_sided;
  return e;
}

// --- Charts: the directions a luminaire covers, seen from x ---------------------------------
//
// A chart maps (a, b) in [0,1]^2 onto a region of directions holding every direction of the
// luminaire, with jac = d omega / (da db). Both the quadrature of the pdf and the chi-square bins
// live on it.
//   Cone   the bounding cone about `axis` with 1 - cos(theta_max) = omc (for a sphere, the axis to
//          its centre and sin(theta_max) = r/D): 1 - cos theta = omc a (2 - a), phi = 2 pi b. The
//          a (2 - a) spacing resolves the silhouette, where the sphere's area and visible
//          densities have an integrable 1/sqrt singularity in cos theta.
//   Plane  (triangles) (theta, phi) about the normal of the triangle's plane, pointing from x
//          towards it, over the ranges the triangle spans: psi = asinh(tan theta) = asinh(rho/h)
//          (rho the distance from the foot of x in the plane, h the height of x) and phi. This is
//          the bounding-cone grid of the issue with a better axis and spacing: a cone about the
//          centre of a triangle seen edge-on holds a sliver a thousand times thinner than itself,
//          while here it fills about half the chart; and psi is linear in theta at the pole and
//          logarithmic in cos theta at the horizon, where the area density seen from very close
//          piles up.
struct Chart {
  enum class Kind { Cone, Plane } kind = Kind::Cone;
  dvec3 axis{0, 0, 1}, t{1, 0, 0}, b{0, 1, 0};
  double omc = 2;                                 // Cone
  double psi0 = 0, psi1 = 0, phi0 = 0, phi1 = 0;  // Plane

  dvec3 direction(double a, double bb, double& jac) const {
    double cos_t, sin_t, phi;
    if (kind == Kind::Cone) {
      const double omc_t = omc * a * (2.0 - a);
      cos_t = 1.0 - omc_t;
      sin_t = std::sqrt(std::max(0.0, omc_t * (2.0 - omc_t)));
      phi = 2.0 * kPi * bb;
      jac = omc * 2.0 * (1.0 - a) * 2.0 * kPi;
    } else {
      // d omega = sin theta d theta d phi, d theta = cos theta d psi.
      const double psi = psi0 + a * (psi1 - psi0);
      cos_t = 1.0 / std::cosh(psi);
      sin_t = std::tanh(psi);
      phi = phi0 + bb * (phi1 - phi0);
      jac = sin_t * cos_t * (psi1 - psi0) * (phi1 - phi0);
    }
    return axis * cos_t + (t * std::cos(phi) + b * std::sin(phi)) * sin_t;
  }

  // The chart coordinates of direction w, in [0,1]; false outside the chart. Directions within
  // 1e-3 of the chart's extent outside it (float rounding of a sample on the silhouette or at a
  // vertex) are clamped onto its edge.
  bool coordinates(const dvec3& w_in, double& a, double& bb) const {
    const dvec3 w = glm::normalize(w_in);
    const double c = glm::dot(w, axis), pt = glm::dot(w, t), pb = glm::dot(w, b);
    const double s2 = pt * pt + pb * pb;  // sin^2 theta, accurate near the axis
    double phi = std::atan2(pb, pt);
    constexpr double tol = 1e-3;
    if (kind == Kind::Cone) {
      const double g = (c > 0 ? s2 / (1.0 + c) : 1.0 - c) / omc;
      if (g > 1.0 + tol) return false;
      a = 1.0 - std::sqrt(std::max(0.0, 1.0 - g));
      bb = (phi < 0 ? phi + 2.0 * kPi : phi) / (2.0 * kPi);
    } else {
      if (!(c > 0)) return false;
      a = (std::asinh(std::sqrt(s2) / c) - psi0) / (psi1 - psi0);
      phi = phi0 + std::remainder(phi - phi0, 2.0 * kPi);
      if (phi < phi0) phi += 2.0 * kPi;
      bb = (phi - phi0) / (phi1 - phi0);
      if (bb > 1.0 + tol && phi - 2.0 * kPi >= phi0 - tol * (phi1 - phi0)) {
        bb = (phi - 2.0 * kPi - phi0) / (phi1 - phi0);
      }
      if (a < -tol || a > 1.0 + tol || bb < -tol || bb > 1.0 + tol) return false;
    }
    a = std::clamp(a, 0.0, 1.0);
    bb = std::clamp(bb, 0.0, 1.0);
    return true;
  }
};

Chart cone_chart(const dvec3& axis, double omc) {
  Chart c;
  c.kind = Chart::Kind::Cone;
  c.axis = glm::normalize(axis);
  basis(c.axis, c.t, c.b);
  c.omc = omc;
  return c;
}

// Distance from the origin to the 2D segment pq.
double origin_to_segment(const glm::dvec2& p, const glm::dvec2& q) {
  const glm::dvec2 d = q - p;
  const double s = std::clamp(-glm::dot(p, d) / glm::dot(d, d), 0.0, 1.0);
  return glm::length(p + s * d);
}

double cross2(const glm::dvec2& a, const glm::dvec2& b) {
  return a.x * b.y - a.y * b.x;
}

// The Plane chart of a triangle seen from x (not in its plane).
Chart triangle_chart(const dl::TriangleLuminaire& tri, const vec3& xf) {
  const dvec3 x = d3(xf), p0 = d3(tri.p0);
  const dvec3 P[3] = {p0, p0 + d3(tri.e1), p0 + d3(tri.e2)};
  const dvec3 N = glm::normalize(glm::cross(d3(tri.e1), d3(tri.e2)));
  const double h = glm::dot(x - p0, N);
  Chart c;
  c.kind = Chart::Kind::Plane;
  c.axis = h > 0 ? -N : N;
  basis(c.axis, c.t, c.b);
  const dvec3 foot = x - h * N;
  glm::dvec2 q[3];
  double rho_max = 0;
  for (int i = 0; i < 3; ++i) {
    q[i] = {glm::dot(P[i] - foot, c.t), glm::dot(P[i] - foot, c.b)};
    rho_max = std::max(rho_max, glm::length(q[i]));
  }
  // Is the foot of x inside the triangle (the origin of the 2D frame)?
  const double s0 = cross2(q[1] - q[0], -q[0]), s1 = cross2(q[2] - q[1], -q[1]),
               s2 = cross2(q[0] - q[2], -q[2]);
  const bool inside = (s0 >= 0 && s1 >= 0 && s2 >= 0) || (s0 <= 0 && s1 <= 0 && s2 <= 0);
  double rho_min = 0;
  if (inside) {
    c.phi0 = 0;
    c.phi1 = 2.0 * kPi;
  } else {
    // A convex triangle not holding the foot spans less than pi in azimuth about it, with the
    // extremes at vertices; the nearest point may lie on an edge.
    rho_min = std::min({origin_to_segment(q[0], q[1]), origin_to_segment(q[1], q[2]),
                        origin_to_segment(q[2], q[0])});
    const glm::dvec2 g = (q[0] + q[1] + q[2]) / 3.0;
    const double ref = std::atan2(g.y, g.x);
    double lo = 1e9, hi = -1e9;
    for (const auto& v : q) {
      const double d = std::remainder(std::atan2(v.y, v.x) - ref, 2.0 * kPi);
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    c.phi0 = ref + lo;
    c.phi1 = ref + hi;
  }
  c.psi0 = std::asinh(rho_min / std::abs(h));
  c.psi1 = std::asinh(rho_max / std::abs(h));
  return c;
}

// --- Quadrature and chi-square on a chart --------------------------------------------------

constexpr int kBins = 16;  // chi-square bins per chart dimension
constexpr int kSub = 32;   // quadrature points per bin and dimension: a 512 x 512 grid
constexpr int kSamplesChi2 = 100000;

// The integral of a pdf (a function of the direction) over each of the kBins^2 bins of the chart.
template <typename Pdf>
std::vector<double> integrate_bins(const Chart& chart, Pdf pdf) {
  std::vector<double> bins(kBins * kBins, 0.0);
  constexpr int m = kBins * kSub;
  const double cell = 1.0 / (double(m) * double(m));
  for (int ia = 0; ia < m; ++ia) {
    for (int ib = 0; ib < m; ++ib) {
      double jac;
      const dvec3 w = chart.direction((ia + 0.5) / m, (ib + 0.5) / m, jac);
      bins[(ia / kSub) * kBins + ib / kSub] += pdf(w) * jac * cell;
    }
  }
  return bins;
}

// The same for lights.pdf.
std::vector<double> integrate_bins(const LightSet& lights, std::size_t i, const vec3& x,
                                   const vec3& n, const Chart& chart) {
  return integrate_bins(chart,
                        [&](const dvec3& w) { return double(lights.pdf(i, x, n, vec3(w))); });
}

double sum(const std::vector<double>& v) {
  double s = 0;
  for (double e : v) s += e;
  return s;
}

std::string table(const std::vector<double>& v, const char* title) {
  std::ostringstream s;
  s << title << " (rows: a, columns: b; last: outside the chart or carrying nothing)\n";
  char buf[32];
  for (int ia = 0; ia < kBins; ++ia) {
    for (int ib = 0; ib < kBins; ++ib) {
      std::snprintf(buf, sizeof buf, "%8.1f", v[ia * kBins + ib]);
      s << buf;
    }
    s << '\n';
  }
  std::snprintf(buf, sizeof buf, "%10.1f\n", v.back());
  s << "  outside:" << buf;
  return s.str();
}

// Every chi-square test of the suite shares the significance 0.01 (Sidak); see kChiSquareTests.
double alpha_per_test();

// The sampled directions against the pdf, whose integrals over the bins are `integral`.
// `covered` is the probability that a sample lands in the chart facing x (1, except for the
// sphere's area density: the visible fraction of its area); `counts` tells whether a sample is
// counted in the chart (false: the outside bin). The pdf's normalization is the integration
// test's business; here the bins' integrals are scaled to `covered` so that the test sees the
// shape.
template <typename Counts>
void expect_fits(const LightSet& lights, std::size_t i, const vec3& x, const vec3& n,
                 const Chart& chart, const std::vector<double>& integral, double covered,
                 std::uint64_t seed, Counts counts) {
  const double total = sum(integral);
  ASSERT_GT(total, 0.0);
  std::vector<double> expected(kBins * kBins + 1), observed(kBins * kBins + 1, 0.0);
  for (int k = 0; k < kBins * kBins; ++k)
    expected[k] = integral[k] / total * covered * kSamplesChi2;
  expected.back() = (1.0 - covered) * kSamplesChi2;
  dl::Rng rng(seed, 17);
  for (int k = 0; k < kSamplesChi2; ++k) {
    const dl::LightSample s = lights.sample(i, x, n, rng.uniform2());
    double a, b;
    if (counts(s) && chart.coordinates(d3(s.wi), a, b)) {
      const int ia = std::min(int(a * kBins), kBins - 1), ib = std::min(int(b * kBins), kBins - 1);
      observed[ia * kBins + ib] += 1;
    } else {
      observed.back() += 1;
    }
  }
  double chi2;
  int dof;
  const double p = chi_square_p_value(observed, expected, &chi2, &dof);
  EXPECT_GE(p, alpha_per_test()) << "chi^2 = " << chi2 << " with " << dof
                                 << " degrees of freedom, p = " << p << "\n"
                                 << table(observed, "observed") << table(expected, "expected");
}

// --- Monte Carlo irradiance ----------------------------------------------------------------

struct Estimate {
  double mean = 0, se = 0;
};

// E = mean of Le max(0, n.wi) / pdf over `count` samples (the red channel).
Estimate irradiance(const LightSet& lights, std::size_t i, const vec3& x, const vec3& n, int count,
                    std::uint64_t seed) {
  dl::Rng rng(seed, 3);
  double mean = 0, m2 = 0;  // Welford: exact for a nearly constant estimator too
  for (int k = 0; k < count; ++k) {
    const dl::LightSample s = lights.sample(i, x, n, rng.uniform2());
    double v = 0;
    if (s.pdf > 0) {
      v = double(s.Le.x) * std::max(0.0, double(glm::dot(n, s.wi))) / double(s.pdf);
    }
    const double d = v - mean;
    mean += d / (k + 1);
    m2 += d * (v - mean);
  }
  return {mean, std::sqrt(m2 / (count - 1) / count)};
}

// The variance of one sample of that estimator, by quadrature over the chart: the integral of
// (Le(w) max(0, n.w))^2 / pdf(w) less E^2, where Le(w) is the radiance sent to x along w.
template <typename Radiance>
double estimator_variance(const LightSet& lights, std::size_t i, const vec3& x, const vec3& n,
                          const Chart& chart, double E, Radiance Le) {
  constexpr int m = 256;
  double s = 0;
  for (int ia = 0; ia < m; ++ia) {
    for (int ib = 0; ib < m; ++ib) {
      double jac;
      const dvec3 w = chart.direction((ia + 0.5) / m, (ib + 0.5) / m, jac);
      const double p = double(lights.pdf(i, x, n, vec3(w)));
      if (!(p > 0)) continue;
      const double v = Le(w) * std::max(0.0, glm::dot(d3(n), w));
      s += v * v / p * jac / (double(m) * m);
    }
  }
  return std::max(0.0, s - E * E);
}

// Enough samples for a standard error of 1% of E (so that the 4-standard-error test has the power
// to see a bias of a few percent), or 0 if that takes more than kMaxSamples. Area sampling seen
// from 1e-3 of a luminaire's size has a variance of ~pi L^2 A / (3 h^2), and the unit-triangle
// density is as bad there: 1e8 samples; those configurations are skipped, with the reason.
constexpr int kMinSamples = 20000, kMaxSamples = 400000;

int samples_for(double variance, double E) {
  if (!(E > 0)) return kMinSamples;
  const double n = std::ceil(variance / (0.01 * E * 0.01 * E));
  if (n > kMaxSamples) return 0;
  return std::max(kMinSamples, static_cast<int>(n));
}

std::string skip_reason(double variance, double E) {
  std::ostringstream s;
  s << "the estimator's standard deviation is " << std::sqrt(variance) / E
    << " E: a 1% standard error takes " << variance / (1e-4 * E * E) << " samples";
  return s.str();
}

// Where the estimator is nearly constant (tiny solid angles) its standard error falls below the
// float rounding of the sampling code, which shifts the estimate by parts in 1e8.
constexpr double kFloatFloor = 1e-6;

void expect_irradiance(const Estimate& e, double expected, const std::string& what) {
  EXPECT_NEAR(e.mean, expected, 4.0 * e.se + kFloatFloor * std::abs(expected))
      << what << ": estimate " << e.mean << " +- " << e.se << ", closed form " << expected;
  if (expected > 0) {
    EXPECT_LT(e.se, 0.02 * expected) << what << ": the test lacks power";
  }
}

// Lambert (1760): the irradiance at x (unit normal n) from a polygon of uniform radiance L,
// E = L/2 |sum gamma_i n . unit(R_i x R_i+1)|, after clipping the polygon to the half-space
// above the tangent plane at x (Sutherland-Hodgman).
double lambert(const std::vector<dvec3>& poly, const dvec3& x, const dvec3& n, double L) {
  std::vector<dvec3> clipped;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const dvec3 &p = poly[k], &q = poly[(k + 1) % poly.size()];
    const double dp = glm::dot(n, p - x), dq = glm::dot(n, q - x);
    if (dp >= 0) clipped.push_back(p);
    if ((dp >= 0) != (dq >= 0)) clipped.push_back(p + (q - p) * (dp / (dp - dq)));
  }
  double s = 0;
  for (std::size_t k = 0; k < clipped.size(); ++k) {
    const dvec3 a = glm::normalize(clipped[k] - x);
    const dvec3 b = glm::normalize(clipped[(k + 1) % clipped.size()] - x);
    const dvec3 c = glm::cross(a, b);
    const double len = glm::length(c);
    if (len == 0) continue;
    s += std::atan2(len, glm::dot(a, b)) * glm::dot(n, c / len);
  }
  return 0.5 * L * std::abs(s);
}

// The vertices of a triangular luminaire, in double.
std::vector<dvec3> vertices(const dl::TriangleLuminaire& t) {
  const dvec3 p0 = d3(t.p0);
  return {p0, p0 + d3(t.e1), p0 + d3(t.e2)};
}

// --- Configurations ------------------------------------------------------------------------

// A generic rigid motion, so that no configuration lines up with the coordinate axes.
dvec3 rotate(const dvec3& v) {
  const dvec3 k = glm::normalize(dvec3(1, 2, 3));
  const double th = 0.7;
  return v * std::cos(th) + glm::cross(k, v) * std::sin(th) +
         k * glm::dot(k, v) * (1 - std::cos(th));
}
const dvec3 kOffset(0.4, -1.3, 2.1);
dvec3 place(const dvec3& local) {
  return rotate(local) + kOffset;
}

dl::TriangleLuminaire make_triangle(const dvec3& a, const dvec3& b, const dvec3& c,
                                    const dl::Emission& e) {
  dl::TriangleLuminaire t;
  t.p0 = vec3(a);
  t.e1 = vec3(b - a);
  t.e2 = vec3(c - a);
  const vec3 cr = glm::cross(t.e1, t.e2);
  t.area = 0.5f * glm::length(cr);
  t.normal = glm::normalize(cr);
  t.emission = e;
  return t;
}

// The triangle of every configuration, in its local frame (z = 0, front side +z), size ~1.
const dvec3 kA(0, 0, 0), kB(1, 0, 0), kC(0.3, 0.9, 0);
const dvec3 kCentroid = (kA + kB + kC) / 3.0;

dl::TriangleLuminaire placed_triangle(const dl::Emission& e = emission()) {
  return make_triangle(place(kA), place(kB), place(kC), e);
}

struct TriangleCase {
  const char* name;
  dvec3 x;  // local frame
  dvec3 n;  // local frame, for the irradiance (the densities ignore it)
};
void PrintTo(const TriangleCase& c, std::ostream* os) {
  *os << c.name;
}

// Distances in units of the triangle's size (its edges are 0.9 to 1.1 long).
const TriangleCase kTriangleCases[] = {
    {"above", {0.5, 0.25, 0.7}, {-0.3, 0.2, -1}},
    {"above_straddling", {0.4, 0.3, 0.5}, {1, 0, 0}},      // the tangent plane cuts the triangle
    {"oblique", {2.0, 1.6, 1.1}, {-1.5, -1.1, -0.6}},      // off to the side
    {"grazing", {3.0, 0.5, 0.02}, {-1, 0.2, -0.5}},        // 0.007 rad above the plane
    {"grazing_extreme", {2.0, -0.8, 2e-4}, {-1, 0.5, 0}},  // 1e-4 rad: a sliver of 1.4e-5 sr
    {"close_centre", kCentroid + dvec3(0, 0, 1e-3), {0, 0, -1}},  // > 6.22 sr: area fallback
    {"close_huge", kCentroid + dvec3(0, 0, 2e-2), {0.3, 0, -1}},  // ~6 sr, no fallback
    {"close_vertex", {3e-4, 2e-4, 1e-3}, {0, 0, -1}},             // 1e-3 above a vertex
    {"close_edge", {0.5, -1e-3, 1e-3}, {0, 1, -1}},               // 1e-3 beside an edge
    {"far_1e3", kCentroid + 1e3 * glm::normalize(dvec3(0.3, -0.2, 1)), {-0.2, 0.2, -1}},  // 4e-7 sr
    {"far_1e4",
     kCentroid + 1e4 * glm::normalize(dvec3(0.2, 0.4, 1)),
     {-0.2, -0.4, -1}},                                                 // < 1e-8 sr
    {"far_grazing", kCentroid + dvec3(800, 600, 30), {-0.8, -0.6, 0}},  // 1.4e-8 sr, edge-on
    {"behind", {0.3, 0.4, -0.6}, {0, 0, 1}},  // the back of a one-sided triangle
};

struct SphereCase {
  const char* name;
  double distance;  // from the centre to x, in radii
  double tilt;      // angle (radians) of n away from the direction towards the centre
};
void PrintTo(const SphereCase& c, std::ostream* os) {
  *os << c.name;
}

const vec3 kSphereCentre(0.3f, -0.7f, 1.1f);
constexpr float kSphereRadius = 0.8f;
const dvec3 kSphereDir = glm::normalize(dvec3(0.4, -0.5, 0.77));  // from the centre towards x

const SphereCase kSphereCases[] = {
    {"ordinary", 3.0, 0.3},
    {"ordinary_straddling", 3.0, 1.45},  // the sphere crosses the tangent plane
    {"near", 1.3, 0.35},
    {"close", 1.0 + 1e-3, 0.0},  // 1e-3 r from the surface: a cone of 0.93 * 2 pi sr
    {"far_1e3", 1e3, 0.8},       // 3e-6 sr
    {"far_1e4", 1e4, 1.4},       // 3e-8 sr
    {"inside", 0.5, 0.3},        // every density falls back to area; nothing faces x
    {"centre", 0.0, 0.0},
};

struct SphereSetup {
  dl::SphereLuminaire sphere;
  vec3 x, n;
  double D;  // |x - centre| of the float x
};

SphereSetup sphere_setup(const SphereCase& c) {
  SphereSetup s;
  s.sphere = dl::SphereLuminaire{kSphereCentre, kSphereRadius, emission()};
  s.x = vec3(d3(kSphereCentre) + c.distance * double(kSphereRadius) * kSphereDir);
  dvec3 t, b;
  basis(-kSphereDir, t, b);
  s.n = vec3(glm::normalize(-kSphereDir * std::cos(c.tilt) + t * std::sin(c.tilt)));
  s.D = glm::length(d3(s.x) - d3(kSphereCentre));
  return s;
}

bool sphere_inside(const SphereSetup& s) {
  return dl::detail::effective_sampling(s.sphere, dl::SphereSampling::SolidAngle, s.x) ==
         dl::SphereSampling::Area;
}

Chart sphere_chart(const SphereSetup& s) {
  if (sphere_inside(s)) {
    const dvec3 axis = s.D > 0 ? (d3(kSphereCentre) - d3(s.x)) / s.D : dvec3(0, 0, 1);
    return cone_chart(axis, 2.0);  // the whole sphere of directions
  }
  const double sn = double(kSphereRadius) / s.D;
  return cone_chart(d3(kSphereCentre) - d3(s.x), sn * sn / (1.0 + std::sqrt(1.0 - sn * sn)));
}

struct SunCase {
  const char* name;
  double half_angle_deg;
  double tilt;  // of n away from the sun's direction
};
void PrintTo(const SunCase& c, std::ostream* os) {
  *os << c.name;
}

const SunCase kSunCases[] = {{"sun", 0.2665, 0.9}, {"wide", 5.0, 0.6}};  // half angles, degrees
const dvec3 kSunDir = glm::normalize(dvec3(0.3, 0.4, 0.866));

dl::SunLuminaire make_sun(double half_deg) {
  dl::SunLuminaire s;
  const double half = half_deg * kPi / 180.0;
  s.direction = vec3(kSunDir);
  s.irradiance = vec3(1000.0f);
  s.cos_half_angle = half > 0 ? float(std::cos(half)) : 1.0f;
  s.one_minus_cos = float(2.0 * std::sin(0.5 * half) * std::sin(0.5 * half));
  s.radiance =
      half > 0 ? vec3(float(1000.0 / (kPi * std::sin(half) * std::sin(half)))) : vec3(0.0f);
  return s;
}

vec3 sun_normal(double tilt) {
  dvec3 t, b;
  basis(kSunDir, t, b);
  return vec3(kSunDir * std::cos(tilt) + t * std::sin(tilt));
}

constexpr dl::TriangleSampling kTriangleDensities[] = {dl::TriangleSampling::Area,
                                                       dl::TriangleSampling::UnitTriangle,
                                                       dl::TriangleSampling::Spherical,
                                                       dl::TriangleSampling::Auto};
constexpr dl::SphereSampling kSphereDensities[] = {
    dl::SphereSampling::Area, dl::SphereSampling::Visible, dl::SphereSampling::SolidAngle};

// The number of chi-square tests in the suite, over which the significance 0.01 is shared.
constexpr int kChiSquareTests =
    int(std::size(kTriangleCases) * std::size(kTriangleDensities) +
        std::size(kSphereCases) * std::size(kSphereDensities) + std::size(kSunCases));

double alpha_per_test() {
  return 1.0 - std::pow(1.0 - 0.01, 1.0 / kChiSquareTests);
}

std::uint64_t seed_of(const std::string& name) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (char ch : name) h = (h ^ static_cast<unsigned char>(ch)) * 1099511628211ull;
  return h;
}

std::string param_name(std::string_view density, const char* config) {
  std::string s = std::string(density) + "_" + config;
  for (char& ch : s)
    if (ch == '-') ch = '_';
  return s;
}

// --- Float conditioning of a sample ---------------------------------------------------------
//
// A sample's pdf is computed from its point; pdf() sees only x and the float direction wi, so the
// ray it follows passes the point at some distance sigma: wi is rounded, and so are x, the point
// and pdf()'s intermediates, by their magnitudes. Where the pdf changes fast across the ray (a
// triangle seen edge-on, a sphere's silhouette, x very close) or the point is at an edge, that
// alone makes the two differ. The comparison allows for it, to first order (the allowance is
// four times the largest difference seen); in ordinary configurations nearly every sample is held
// to 1e-3, while from 1e-3 or 1e4 sizes away float arithmetic leaves less to hold.

constexpr double kEps = 0x1p-24;  // float rounding

// sigma, in world units; `scale` is the size of the luminaire's coordinates.
double ray_offset(const vec3& x, const dl::LightSample& s, double scale) {
  const double dist = std::isfinite(s.distance) ? double(s.distance) : 0.0;
  return 2.0 * kEps * (dist + glm::length(d3(x)) + glm::length(d3(s.point)) + scale);
}

struct Allowance {
  bool miss = false;  // pdf() may miss the luminaire along wi
  double rel = 1e-3;  // the relative difference allowed when it does not
};

// kappa: the relative change of the pdf over the offset. Beyond 1/4 the first order says nothing:
// any value is allowed.
Allowance from_conditioning(double kappa, bool miss) {
  if (kappa > 0.25) return {true, std::numeric_limits<double>::infinity()};
  return {miss, 1e-3 + 2.0 * kappa};
}

// Triangles. Offsetting the ray by sigma moves the point hit by sigma / cos theta' in the plane
// (theta' to the plane's normal) and its distance d by sigma tan theta': the area density
// (d^2 / cos theta') changes by 2 sigma tan / d; the unit-triangle one (1 / cos^3 to its plane's
// normal) by 3 tan times the direction's rounding sigma / d; a point that near an edge may miss.
Allowance triangle_allowance(const dl::TriangleLuminaire& t, dl::TriangleSampling density,
                             const vec3& xf, const dl::LightSample& s) {
  const std::vector<dvec3> v = vertices(t);
  const double sigma =
      ray_offset(xf, s, glm::length(v[0]) + glm::length(d3(t.e1)) + glm::length(d3(t.e2)));
  const dvec3 x = d3(xf), w = glm::normalize(d3(s.wi)), p = d3(s.point);
  const double d = glm::length(p - x);
  const dvec3 N = glm::normalize(glm::cross(d3(t.e1), d3(t.e2)));
  const double cos_p = std::abs(glm::dot(N, w));
  double edge = 1e30;  // distance of the point from the triangle's edges, in its plane
  for (int k = 0; k < 3; ++k) {
    const dvec3 a = v[k], e = glm::normalize(v[(k + 1) % 3] - a);
    const dvec3 r = (p - a) - e * glm::dot(p - a, e);
    edge = std::min(edge, glm::length(r - N * glm::dot(r, N)));
  }
  const bool miss = edge < 4.0 * sigma / cos_p;
  switch (dl::detail::effective_sampling(t, density, xf)) {
    case dl::TriangleSampling::Area:
      return from_conditioning(2.0 * sigma / (d * cos_p), miss);
    case dl::TriangleSampling::UnitTriangle: {
      const dvec3 q[3] = {glm::normalize(v[0] - x), glm::normalize(v[1] - x),
                          glm::normalize(v[2] - x)};
      const double c = std::abs(glm::dot(glm::normalize(glm::cross(q[1] - q[0], q[2] - q[0])), w));
      return from_conditioning(3.0 * sigma / (d * c), miss);
    }
    case dl::TriangleSampling::Spherical:
    case dl::TriangleSampling::Auto:  // never effective: resolved to area or spherical
      break;
  }
  return {miss, 1e-3};  // constant
}

// Spheres. Offsetting the ray by sigma changes cos_l^2 = 1 - |perp|^2 / r^2 (cos_l at the point)
// by about 2 sigma / r and the distance by sigma / cos_l: the area and visible densities
// (d^2 / cos_l) change by sigma / (r cos_l^2) + 2 sigma / (d cos_l); the cone's is constant; a
// point that near the silhouette may miss.
Allowance sphere_allowance(const SphereSetup& st, bool constant, const dl::LightSample& s) {
  const double r = kSphereRadius;
  const double sigma = ray_offset(st.x, s, glm::length(d3(kSphereCentre)) + r);
  const double cos_l = std::abs(glm::dot(d3(s.normal), glm::normalize(d3(s.wi))));
  const double silhouette = sigma / (r * cos_l * cos_l);
  if (constant) return {silhouette > 0.25, 1e-3};
  return from_conditioning(silhouette + 2.0 * sigma / (double(s.distance) * cos_l), false);
}

// Requirement 2 over 20000 samples: those `considered` (on the side facing x) are compared,
// each within its allowance; at least 80% of them must be held to one (not excused as
// ill-conditioned).
template <typename Select, typename Allow>
void expect_consistent(const LightSet& lights, std::size_t i, const vec3& x, const vec3& n,
                       std::uint64_t seed, const std::string& name, Select considered,
                       Allow allow) {
  dl::Rng rng(seed, 5);
  int total = 0, held = 0;
  for (int k = 0; k < 20000; ++k) {
    const dl::LightSample s = lights.sample(i, x, n, rng.uniform2());
    ASSERT_TRUE(finite(s)) << name << ": sample " << k;
    if (!considered(s)) continue;
    ++total;
    const Allowance a = allow(s);
    const float q = lights.pdf(i, x, n, s.wi);
    if (!std::isfinite(a.rel) || (q == 0.0f && a.miss)) continue;
    ++held;
    ASSERT_NEAR(double(q), double(s.pdf), a.rel * double(s.pdf))
        << name << ": sample " << k << " towards (" << s.wi.x << ", " << s.wi.y << ", " << s.wi.z
        << "), allowed relative difference " << a.rel;
  }
  EXPECT_GT(total, 0) << name;
  EXPECT_GE(held, 0.8 * total) << name << ": " << total - held << " of " << total
                               << " samples excused as ill-conditioned";
}

// --- Triangles -----------------------------------------------------------------------------

// Requirement 4 for one triangle: Lambert's formula (clipped to the tangent plane), nothing from
// behind a one-sided triangle; sampled as often as the estimator's variance asks.
void expect_triangle_irradiance(const LightSet& lights, const dl::TriangleLuminaire& t,
                                const vec3& x, const vec3& n, std::uint64_t seed,
                                const std::string& name) {
  const bool front = glm::dot(d3(x) - d3(t.p0), d3(t.normal)) > 0;
  const double expected =
      front || t.emission.two_sided ? lambert(vertices(t), d3(x), d3(n), kRadiance) : 0.0;
  const auto Le = [&](const dvec3& w) {
    return double(dl::emitted_radiance(t.emission, float(-glm::dot(d3(t.normal), w))).x);
  };
  const double var = estimator_variance(lights, 0, x, n, triangle_chart(t, x), expected, Le);
  const int count = samples_for(var, expected);
  if (count == 0) {
    GTEST_SKIP() << name << " (in effect "
                 << to_string(dl::detail::effective_sampling(t, lights.options().triangles, x))
                 << "): " << skip_reason(var, expected);
  }
  expect_irradiance(irradiance(lights, 0, x, n, count, seed), expected, name);
}

class TriangleDensity
    : public ::testing::TestWithParam<std::tuple<TriangleCase, dl::TriangleSampling>> {
 protected:
  void SetUp() override {
    const auto& [c, d] = GetParam();
    density = d;
    tri = placed_triangle();
    x = vec3(place(c.x));
    n = vec3(glm::normalize(rotate(c.n)));
    lights = LightSet({tri}, dl::SamplingOptions{d, dl::SphereSampling::Area});
    name = param_name(dl::to_string(d), c.name);
  }
  dl::TriangleSampling density{};
  dl::TriangleLuminaire tri{};
  vec3 x{0.0f}, n{0.0f};
  LightSet lights;
  std::string name;
};

// 1. Over the chart, which holds every direction towards the triangle.
TEST_P(TriangleDensity, PdfIntegratesToOne) {
  const double total = sum(integrate_bins(lights, 0, x, n, triangle_chart(tri, x)));
  EXPECT_NEAR(total, 1.0, 0.01) << name;
}

// 2. Every sample carrying a pdf: the whole triangle is visible from x (from behind, a one-sided
// triangle sends nothing, but its density is the same).
TEST_P(TriangleDensity, SamplePdfMatchesQuery) {
  expect_consistent(
      lights, 0, x, n, seed_of(name), name, [](const dl::LightSample& s) { return s.pdf > 0; },
      [&](const dl::LightSample& s) { return triangle_allowance(tri, density, x, s); });
}

// 3.
TEST_P(TriangleDensity, SampledDirectionsFitThePdf) {
  const Chart chart = triangle_chart(tri, x);
  expect_fits(lights, 0, x, n, chart, integrate_bins(lights, 0, x, n, chart), 1.0, seed_of(name),
              [](const dl::LightSample& s) { return s.pdf > 0; });
}

// 4.
TEST_P(TriangleDensity, IrradianceMatchesLambert) {
  expect_triangle_irradiance(lights, tri, x, n, seed_of(name), name);
}

// The same for a two-sided triangle (from behind it, too).
TEST_P(TriangleDensity, TwoSidedIrradianceMatchesLambert) {
  const dl::TriangleLuminaire two = placed_triangle(emission(0.0f, true));
  expect_triangle_irradiance(LightSet({two}, lights.options()), two, x, n, seed_of(name) + 1, name);
}

INSTANTIATE_TEST_SUITE_P(Configurations, TriangleDensity,
                         ::testing::Combine(::testing::ValuesIn(kTriangleCases),
                                            ::testing::ValuesIn(kTriangleDensities)),
                         [](const auto& p) {
                           return param_name(dl::to_string(std::get<1>(p.param)),
                                             std::get<0>(p.param).name);
                         });

const TriangleCase& triangle_case(const char* name) {
  for (const TriangleCase& c : kTriangleCases)
    if (std::string(c.name) == name) return c;
  throw std::logic_error(name);
}

// The configurations reach both sides of the directional densities' fallback to area, and the
// tiny and huge solid angles they claim.
TEST(TriangleConfigurations, CoverBothSidesOfTheFallback) {
  const dl::TriangleLuminaire tri = placed_triangle();
  const auto effective = [&](const char* name, double* omega) {
    return dl::detail::effective_sampling(tri, dl::TriangleSampling::Spherical,
                                          vec3(place(triangle_case(name).x)), omega);
  };
  double omega = 0;
  EXPECT_EQ(effective("close_centre", &omega), dl::TriangleSampling::Area);
  EXPECT_GT(omega, dl::detail::kMaxTriangleSolidAngle);
  EXPECT_EQ(effective("far_1e4", &omega), dl::TriangleSampling::Area);
  EXPECT_LT(omega, dl::detail::kMinTriangleSolidAngle);
  EXPECT_EQ(effective("close_huge", &omega), dl::TriangleSampling::Spherical);
  EXPECT_GT(omega, 5.5);
  EXPECT_EQ(effective("far_grazing", &omega), dl::TriangleSampling::Spherical);
  EXPECT_LT(omega, 3e-8);
  EXPECT_EQ(effective("far_1e3", &omega), dl::TriangleSampling::Spherical);
  EXPECT_LT(omega, 1e-6);
  EXPECT_EQ(effective("grazing_extreme", &omega), dl::TriangleSampling::Spherical);
  EXPECT_LT(omega, 3e-5);
}


// `auto` is spherical within 3 longest edges of the centroid and area beyond, on both sides of
// that distance along several directions, and sample and pdf() follow the same choice.
TEST(TriangleAuto, IsSphericalCloseAndAreaFar) {
  const dl::TriangleLuminaire tri = placed_triangle();
  const dvec3 c = d3(tri.p0) + (d3(tri.e1) + d3(tri.e2)) / 3.0;
  const double edge = std::max({glm::length(d3(tri.e1)), glm::length(d3(tri.e2)),
                                glm::length(d3(tri.e2 - tri.e1))});
  const LightSet lights({tri}, {dl::TriangleSampling::Auto, dl::SphereSampling::SolidAngle});
  const LightSet spherical({tri}, {dl::TriangleSampling::Spherical, dl::SphereSampling::SolidAngle});
  const LightSet area({tri}, {dl::TriangleSampling::Area, dl::SphereSampling::SolidAngle});
  for (const dvec3& dir : {dvec3(0, 0, 1), glm::normalize(dvec3(1, 1, 0.3)),
                           glm::normalize(dvec3(-0.2, 0.5, -1))}) {
    for (const double reach : {0.3, 2.9, 3.1, 30.0}) {
      const vec3 x(c + dir * (reach * edge));
      const auto expected = reach < 3 ? dl::TriangleSampling::Spherical : dl::TriangleSampling::Area;
      EXPECT_EQ(dl::detail::effective_sampling(tri, dl::TriangleSampling::Auto, x), expected)
          << "at " << reach << " edges";
      const LightSet& same = reach < 3 ? spherical : area;
      const dl::LightSample s = lights.sample(0, x, vec3(0, 0, 1), {0.3f, 0.6f});
      const dl::LightSample t = same.sample(0, x, vec3(0, 0, 1), {0.3f, 0.6f});
      EXPECT_EQ(s.wi, t.wi) << "at " << reach << " edges";
      EXPECT_EQ(s.pdf, t.pdf) << "at " << reach << " edges";
      if (s.pdf > 0) {
        EXPECT_EQ(lights.pdf(0, x, vec3(0, 0, 1), s.wi), same.pdf(0, x, vec3(0, 0, 1), s.wi));
      }
    }
  }
}
// A LightSet resolves `auto` from the reach it keeps per luminaire: among a sphere and a sun, each
// of two triangles' samples and pdfs are bit for bit those that resolve `auto` from the triangle.
TEST(TriangleAuto, EachLuminaireOfASetKeepsItsOwnReach) {
  const dl::TriangleLuminaire big = placed_triangle();
  dl::TriangleLuminaire small = big;
  small.p0 += vec3(0.5f, 0.0f, 0.0f);
  small.e1 *= 0.1f, small.e2 *= 0.1f, small.area *= 0.01f;
  const dl::SamplingOptions automatic{dl::TriangleSampling::Auto, dl::SphereSampling::SolidAngle};
  const LightSet set({dl::SphereLuminaire{kSphereCentre, kSphereRadius, emission()}, big, make_sun(0.2665), small},
                     automatic);
  dl::Rng rng(5, 0);
  for (int k = 0; k < 2000; ++k) {
    const vec3 x = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 6.0f - vec3(3.0f);
    const glm::vec2 u = rng.uniform2();
    for (const auto& [i, tri] : {std::pair<std::size_t, dl::TriangleLuminaire>{1, big}, {3, small}}) {
      const dl::LightSample s = set.sample(i, x, vec3(0, 0, 1), u);
      const dl::LightSample t = dl::detail::sample_triangle(tri, dl::TriangleSampling::Auto, x, u);
      ASSERT_EQ(s.wi, t.wi) << "luminaire " << i << " sample " << k;
      ASSERT_EQ(s.pdf, t.pdf) << "luminaire " << i << " sample " << k;
      if (s.pdf > 0) {
        ASSERT_EQ(set.pdf(i, x, vec3(0, 0, 1), s.wi), dl::detail::pdf_triangle(tri, dl::TriangleSampling::Auto, x, s.wi));
      }
    }
  }
}

// The fallback is decided without the arctangent (from tan(Omega / 2) against the tangents of the
// thresholds); it agrees with the solid angle effective_sampling reports, on both sides of each
// threshold: x moved along a line until Omega crosses it (by bisection), then 1e-7 either way.
TEST(TriangleFallback, AgreesWithTheSolidAngleAtBothThresholds) {
  const dl::TriangleLuminaire tri = placed_triangle();
  const dvec3 N = d3(tri.normal), centre = place(kCentroid);
  const auto omega_at = [&](const dvec3& x) {
    double omega = 0;
    dl::detail::effective_sampling(tri, dl::TriangleSampling::Spherical, vec3(x), &omega);
    return omega;
  };
  struct Line {
    dvec3 from, dir;  // x = from + t dir, t > 0
    double threshold;
  };
  dl::Rng rng(31, 0);
  std::vector<Line> lines;
  for (int k = 0; k < 40; ++k) {
    const glm::vec2 a = rng.uniform2();
    // Far away along a random direction in front (Omega falls through 1e-8) and straight above a
    // random interior point (Omega rises through 6.22 as x nears the plane).
    const double z = 0.05 + 0.95 * double(a.x), phi = 2 * kPi * double(a.y);
    dvec3 t, b;
    basis(N, t, b);
    const dvec3 dir = N * z + (t * std::cos(phi) + b * std::sin(phi)) * std::sqrt(1 - z * z);
    lines.push_back({centre, dir, dl::detail::kMinTriangleSolidAngle});
    const glm::vec2 c = rng.uniform2();
    const double s = std::sqrt(double(c.x)), w = double(c.y);
    const dvec3 inner = place(kA + (kB - kA) * (s * (1 - w)) + (kC - kA) * (s * w));
    lines.push_back({inner, N, dl::detail::kMaxTriangleSolidAngle});
  }
  for (const Line& l : lines) {
    const bool far = l.threshold < 1.0;
    double lo = far ? 1.0 : 1e-6, hi = far ? 1e6 : 1.0;  // Omega(lo) above, Omega(hi) below
    for (int it = 0; it < 200; ++it) {
      const double mid = std::sqrt(lo * hi);
      (omega_at(l.from + mid * l.dir) > l.threshold ? lo : hi) = mid;
    }
    int sides = 0;  // bit 0: a point falls back, bit 1: one does not
    for (const double t : {lo * (1 - 1e-7), lo, hi, hi * (1 + 1e-7)}) {
      const vec3 x = vec3(l.from + t * l.dir);
      for (const dl::TriangleSampling density :
           {dl::TriangleSampling::UnitTriangle, dl::TriangleSampling::Spherical}) {
        double omega = 0;
        const dl::TriangleSampling e = dl::detail::effective_sampling(tri, density, x, &omega);
        const bool directional = omega >= dl::detail::kMinTriangleSolidAngle &&
                                 omega <= dl::detail::kMaxTriangleSolidAngle;
        ASSERT_EQ(e, directional ? density : dl::TriangleSampling::Area)
            << to_string(density) << ": omega " << omega << " at t " << t;
        sides |= directional ? 2 : 1;
      }
    }
    EXPECT_EQ(sides, 3) << "threshold " << l.threshold << ": one side only";
  }
}

// x exactly in the triangle's plane: the triangle subtends no solid angle, so there is nothing to
// integrate or to fit; instead every sample carries nothing (pdf 0), every query is 0, and a
// one-sided triangle cannot contribute. The plane is z = 0 exactly, so that x is in it exactly.
TEST(TriangleInPlane, CarriesNothingAndIsFinite) {
  const dl::TriangleLuminaire tri = make_triangle(kA, kB, kC, emission());
  const vec3 points[] = {{2.0f, 0.5f, 0.0f},
                         {0.4f, 0.3f, 0.0f},
                         {0.0f, 0.0f, 0.0f},
                         {0.5f, 0.0f, 0.0f}};  // beside, inside, at a vertex, on an edge
  const vec3 normals[] = {{0, 0, 1}, glm::normalize(vec3(-1, 0.2f, 0.4f))};
  for (dl::TriangleSampling density : kTriangleDensities) {
    const LightSet lights({tri}, {density, dl::SphereSampling::Area});
    for (const vec3& x : points) {
      EXPECT_EQ(dl::detail::effective_sampling(tri, density, x), dl::TriangleSampling::Area);
      dl::Rng rng(11, 0);
      for (int k = 0; k < 2000; ++k) {
        const dl::LightSample s = lights.sample(0, x, normals[0], rng.uniform2());
        ASSERT_TRUE(finite(s));
        ASSERT_EQ(s.pdf, 0.0f) << to_string(density) << " at " << x.x << ", " << x.y;
        ASSERT_EQ(s.Le, vec3(0.0f));
        const glm::vec2 a = rng.uniform2();
        const vec3 w = glm::normalize(vec3(a.x - 0.5f, a.y - 0.5f, rng.uniform() - 0.5f));
        ASSERT_EQ(lights.pdf(0, x, normals[0], w), 0.0f);
        ASSERT_EQ(lights.pdf(0, x, normals[0], glm::normalize(vec3(w.x, w.y, 0.0f))), 0.0f);
      }
      for (const vec3& n : normals) EXPECT_FALSE(lights.can_contribute(0, x, n));
    }
  }
}

// The same plane tilted (x in it only to float accuracy): whatever the samples carry stays finite
// and negligible, against the irradiance at a point just off the plane.
TEST(TriangleInPlane, TiltedPlaneGivesNegligibleIrradiance) {
  const dl::TriangleLuminaire tri = placed_triangle(emission(0.0f, true));
  const vec3 x = vec3(place({2.0, 0.5, 0.0})), n = vec3(glm::normalize(rotate({-1, 0, 0.3})));
  const double near_plane =
      lambert(vertices(tri), d3(vec3(place({2.0, 0.5, 0.05}))), d3(n), kRadiance);
  for (dl::TriangleSampling density : kTriangleDensities) {
    const LightSet lights({tri}, {density, dl::SphereSampling::Area});
    dl::Rng rng(12, 0);
    for (int k = 0; k < 2000; ++k) ASSERT_TRUE(finite(lights.sample(0, x, n, rng.uniform2())));
    const Estimate e = irradiance(lights, 0, x, n, 20000, 13);
    EXPECT_LT(std::abs(e.mean), 1e-3 * near_plane) << to_string(density);
  }
}

// A quad as two luminaires: the sum of their estimates against Lambert's formula for the quad.
TEST(TriangleIrradiance, QuadMatchesLambert) {
  const dvec3 q[4] = {place({0, 0, 0}), place({1.2, 0, 0}), place({1.2, 0.8, 0}),
                      place({0, 0.8, 0})};
  const std::vector<dl::LuminaireShape> shapes = {make_triangle(q[0], q[1], q[2], emission()),
                                                  make_triangle(q[0], q[2], q[3], emission())};
  const dvec3 points[][2] = {{{0.6, 0.4, 0.9}, {0, 0, -1}},
                             {{-0.5, 1.5, 0.4}, {0.5, -0.5, -0.4}},
                             {{0.3, 0.2, 0.3}, {0.8, 0.3, -1}},     // the plane cuts the quad
                             {{2.5, -1.0, 0.1}, {-1, 0.4, -0.1}}};  // grazing
  std::uint64_t seed = 100;
  for (dl::TriangleSampling density : kTriangleDensities) {
    const LightSet lights(shapes, {density, dl::SphereSampling::Area});
    for (const auto& [xl, nl] : points) {
      const vec3 x = vec3(place(xl)), n = vec3(glm::normalize(rotate(nl)));
      const Estimate a = irradiance(lights, 0, x, n, 50000, seed++);
      const Estimate b = irradiance(lights, 1, x, n, 50000, seed++);
      const Estimate e{a.mean + b.mean, std::hypot(a.se, b.se)};
      expect_irradiance(e, lambert({q[0], q[1], q[2], q[3]}, d3(x), d3(n), kRadiance),
                        std::string(to_string(density)) + " quad");
    }
  }
}

// E = integral over the triangle of L cos^m(theta') max(0, cos theta) cos theta' / d^2 dA, by a
// midpoint rule on the map (s, t) -> p0 + s ((1 - t) e1 + t e2) (Jacobian 2 A s).
double integrate_cos_m(const dl::TriangleLuminaire& tri, const dvec3& x, const dvec3& n, double m,
                       bool two_sided) {
  const dvec3 p0 = d3(tri.p0), e1 = d3(tri.e1), e2 = d3(tri.e2);
  const dvec3 nl = glm::normalize(glm::cross(e1, e2));
  const double area = 0.5 * glm::length(glm::cross(e1, e2));
  constexpr int k = 400;
  double s = 0;
  for (int i = 0; i < k; ++i) {
    const double u = (i + 0.5) / k;
    for (int j = 0; j < k; ++j) {
      const double v = (j + 0.5) / k;
      const dvec3 d = p0 + u * ((1 - v) * e1 + v * e2) - x;
      const double d2 = glm::dot(d, d), dist = std::sqrt(d2);
      double cl = -glm::dot(nl, d) / dist;
      if (two_sided) cl = std::abs(cl);
      if (cl <= 0) continue;
      s += std::pow(cl, m) * cl * std::max(0.0, glm::dot(n, d) / dist) / d2 * 2 * area * u;
    }
  }
  return double(kRadiance) * s / (double(k) * k);
}

// Emission cos^m (m > 0): the estimate against direct integration over the triangle.
TEST(TriangleIrradiance, EmissionExponentMatchesIntegration) {
  struct Case {
    float m;
    bool two_sided;
    dvec3 x, n;
  };
  const Case cases[] = {{3.0f, false, {0.4, 0.5, 0.6}, {0.2, 0, -1}},
                        {20.0f, false, {0.5, 0.3, 1.2}, {0, 0.1, -1}},
                        {1.5f, true, {0.2, 0.6, -0.5}, {0.1, -0.3, 1}},  // behind
                        {7.5f, true, {1.2, 0.3, 0.5}, {-0.5, 0, -1}}};
  std::uint64_t seed = 200;
  for (dl::TriangleSampling density : kTriangleDensities) {
    for (const Case& c : cases) {
      const dl::TriangleLuminaire tri = placed_triangle(emission(c.m, c.two_sided));
      const LightSet lights({tri}, {density, dl::SphereSampling::Area});
      const vec3 x = vec3(place(c.x)), n = vec3(glm::normalize(rotate(c.n)));
      const double expected = integrate_cos_m(tri, d3(x), d3(n), double(c.m), c.two_sided);
      expect_irradiance(irradiance(lights, 0, x, n, 60000, seed++), expected,
                        std::string(to_string(density)) + " m = " + std::to_string(c.m));
    }
  }
}

// The integral of emitted_radiance(e, cos) |cos| over the whole sphere of directions (one-sided
// emission vanishes behind): W m^-2 per unit area of the surface.
double exitance(const dl::Emission& e) {
  constexpr int k = 200000;
  double s = 0;
  for (int i = 0; i < k; ++i) {
    const double mu = -1.0 + (i + 0.5) * 2.0 / k;
    s += double(dl::emitted_radiance(e, float(mu)).x) * std::abs(mu);
  }
  return 2.0 * kPi * s * 2.0 / k;
}

// power(): the area times that integral, for triangles one- and two-sided and for spheres.
TEST(LuminairePower, MatchesTheIntegralOfEmittedRadiance) {
  for (float m : {0.0f, 1.0f, 7.5f, 50.0f}) {
    for (bool two_sided : {false, true}) {
      const dl::Emission e = emission(m, two_sided);
      const dl::TriangleLuminaire tri = placed_triangle(e);
      const double area = 0.5 * glm::length(glm::cross(d3(tri.e1), d3(tri.e2)));
      const dl::SphereLuminaire sph{kSphereCentre, kSphereRadius, emission(m)};
      const LightSet lights({tri, sph}, {});
      const double t_expected = area * exitance(e);
      EXPECT_NEAR(double(lights.power(0).x), t_expected, 1e-4 * t_expected) << m << two_sided;
      const double r = kSphereRadius;
      const double s_expected = 4 * kPi * r * r * exitance(emission(m));
      EXPECT_NEAR(double(lights.power(1).x), s_expected, 1e-4 * s_expected) << m;
    }
  }
  const LightSet sun({make_sun(0.2665), make_sun(0.0)}, {});  // per unit cross-section: W m^-2
  EXPECT_EQ(sun.power(0), vec3(1000.0f));
  EXPECT_EQ(sun.power(1), vec3(1000.0f));
  const LightSet over({make_sun(0.2665)}, {}, 12.5f);  // over a scene's 12.5 m^2
  EXPECT_EQ(over.power(0), vec3(12500.0f));
}

// --- Spheres -------------------------------------------------------------------------------

class SphereDensity : public ::testing::TestWithParam<std::tuple<SphereCase, dl::SphereSampling>> {
 protected:
  void SetUp() override {
    const auto& [c, d] = GetParam();
    density = d;
    setup = sphere_setup(c);
    lights = LightSet({setup.sphere}, dl::SamplingOptions{dl::TriangleSampling::Area, d});
    name = param_name(dl::to_string(d), c.name);
    inside = sphere_inside(setup);
  }
  // The area density's samples on the far half face away from x: their directions are already
  // covered by the near half, so pdf() (the density of the first point hit) integrates over the
  // cone to the fraction of the area that faces x, (1 - r/D)/2. From inside, every direction hits
  // the sphere once: all densities fall back to area, which covers the whole sphere.
  double covered() const {
    if (inside || density != dl::SphereSampling::Area) return 1.0;
    return 0.5 * (1.0 - double(kSphereRadius) / setup.D);
  }
  // The solid-angle density of sampling the first sphere point hit along unit w, in double.
  double reference_pdf(const dvec3& w) const {
    const dvec3 oc = d3(setup.x) - d3(kSphereCentre);
    const double r = kSphereRadius, b = glm::dot(oc, w);
    const dvec3 perp = oc - b * w;
    const double disc = r * r - glm::dot(perp, perp);
    if (disc < 0) return 0.0;
    const double root = std::sqrt(disc), dist = -b - root > 0 ? -b - root : -b + root;
    if (!(dist > 0)) return 0.0;
    const double cos_l = root / r;  // at the point hit
    if (inside || density == dl::SphereSampling::Area)
      return dist * dist / (4 * kPi * r * r * cos_l);
    if (density == dl::SphereSampling::Visible) {
      return dist * dist / (2 * kPi * r * r * (1 - r / setup.D) * cos_l);
    }
    const double sn = r / setup.D;
    return 1.0 / (2 * kPi * sn * sn / (1 + std::sqrt(1 - sn * sn)));
  }
  // Samples facing x (from inside: all, as none faces x there and each is the only point hit).
  bool faces(const dl::LightSample& s) const {
    return s.pdf > 0 && (inside || glm::dot(d3(s.normal), d3(s.wi)) < 0);
  }
  dl::SphereSampling density{};
  SphereSetup setup{};
  LightSet lights;
  std::string name;
  bool inside = false;
};

// 1. Seen from 1e4 radii the cone is 1e-4 rad wide, and float directions, some 6e-8 rad apart,
// sample the 1/sqrt singularity of the area and visible densities at the silhouette coarsely:
// pdf() at float directions integrates to 0.992 there (0.997 from 1e3), inside the 1%.
TEST_P(SphereDensity, PdfIntegratesOverItsCone) {
  const double total = sum(integrate_bins(lights, 0, setup.x, setup.n, sphere_chart(setup)));
  EXPECT_NEAR(total, covered(), 0.01 * covered()) << name;
}

// 2. Samples facing x (for the area density, the far half's pdf is not the first hit's).
TEST_P(SphereDensity, SamplePdfMatchesQuery) {
  const bool constant = !inside && density == dl::SphereSampling::SolidAngle;
  expect_consistent(
      lights, 0, setup.x, setup.n, seed_of(name), name,
      [this](const dl::LightSample& s) { return faces(s); },
      [&](const dl::LightSample& s) { return sphere_allowance(setup, constant, s); });
}

// 3. For the area density the far half's samples go to the extra bin, expecting 1 - covered.
// The bins integrate the density's formula in double: seen from 1e4 radii, the last 3% of the
// visible density's mass lies within float rounding of the silhouette, where pdf() of a float
// direction cannot tell the point it hits (the integration test and the comparison with samples
// hold pdf() to the same formula).
TEST_P(SphereDensity, SampledDirectionsFitThePdf) {
  const Chart chart = sphere_chart(setup);
  const std::vector<double> integral =
      integrate_bins(chart, [this](const dvec3& w) { return reference_pdf(w); });
  expect_fits(lights, 0, setup.x, setup.n, chart, integral, covered(), seed_of(name),
              [this](const dl::LightSample& s) { return faces(s); });
}

// 4. A sphere entirely above the tangent plane: E = pi L sin^2(theta_max) cos(theta); one
// straddling it: direct integration of L max(0, n.w) over its cone; from inside: nothing.
TEST_P(SphereDensity, IrradianceMatchesClosedForm) {
  const dvec3 to_c = d3(kSphereCentre) - d3(setup.x);
  const double r = kSphereRadius;
  const Chart chart = sphere_chart(setup);
  double expected = 0;
  if (!inside) {
    if (glm::dot(d3(setup.n), to_c) > r) {
      const double cos_t = glm::dot(d3(setup.n), to_c) / setup.D;
      expected = kPi * double(kRadiance) * (r / setup.D) * (r / setup.D) * cos_t;
    } else {
      constexpr int m = 1024;
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < m; ++j) {
          double jac;
          const dvec3 w = chart.direction((i + 0.5) / m, (j + 0.5) / m, jac);
          expected +=
              double(kRadiance) * std::max(0.0, glm::dot(d3(setup.n), w)) * jac / (double(m) * m);
        }
      }
    }
  }
  const auto Le = [&](const dvec3&) { return inside ? 0.0 : double(kRadiance); };
  const double var = estimator_variance(lights, 0, setup.x, setup.n, chart, expected, Le);
  const int count = samples_for(var, expected);
  if (count == 0) GTEST_SKIP() << name << ": " << skip_reason(var, expected);
  expect_irradiance(irradiance(lights, 0, setup.x, setup.n, count, seed_of(name)), expected, name);
}

INSTANTIATE_TEST_SUITE_P(Configurations, SphereDensity,
                         ::testing::Combine(::testing::ValuesIn(kSphereCases),
                                            ::testing::ValuesIn(kSphereDensities)),
                         [](const auto& p) {
                           return param_name(dl::to_string(std::get<1>(p.param)),
                                             std::get<0>(p.param).name);
                         });

// The cone's samples follow u exactly: the direction's angle from the axis is the one u asks for
// (1 - cos theta = r^2 (1 - cos theta_max), r^2 the concentric disc's: max(|2 u.x - 1|,
// |2 u.y - 1|)^2), to float rounding, also where x nearly touches the sphere or is far from it;
// the point is on the sphere and on the ray from x along wi.
TEST(SphereCone, DirectionsFollowU) {
  const dl::SphereLuminaire sphere{kSphereCentre, kSphereRadius, emission()};
  const LightSet lights({sphere}, {dl::TriangleSampling::Area, dl::SphereSampling::SolidAngle});
  for (const double gap : {1e-4, 1e-3, 0.3, 3.0, 1e3}) {  // (D - r) / r
    const vec3 x = vec3(d3(kSphereCentre) + (1 + gap) * double(kSphereRadius) * kSphereDir);
    const dvec3 c = d3(kSphereCentre), to_c = c - d3(x);
    const double D = glm::length(to_c), r = kSphereRadius, sn = r / D;
    const double omc = sn * sn / (1 + std::sqrt((D - r) * (D + r)) / D);
    const double theta_max = 2 * std::asin(std::sqrt(omc / 2));
    constexpr int m = 64;
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < m; ++j) {
        const glm::vec2 u{(float(i) + 0.5f) / m, (float(j) + 0.5f) / m};
        const dl::LightSample s = lights.sample(0, x, vec3(kSphereDir), u);
        const dvec3 w = glm::normalize(d3(s.wi));
        const double theta = 2 * std::asin(0.5 * glm::length(w - to_c / D));
        const double ring = std::max(std::abs(2.0 * double(u.x) - 1.0), std::abs(2.0 * double(u.y) - 1.0));
        const double expected = 2 * std::asin(std::sqrt(ring * ring * omc / 2));
        ASSERT_NEAR(theta, expected, 1e-4 * theta_max + 8 * kEps)
            << "gap " << gap << ", u (" << u.x << ", " << u.y << ")";
        const double sigma = ray_offset(x, s, glm::length(c) + r);
        ASSERT_NEAR(glm::length(d3(s.point) - c), r, 8 * kEps * (glm::length(c) + r))
            << "gap " << gap;
        ASSERT_LT(glm::length(d3(x) + double(s.distance) * w - d3(s.point)), 8 * sigma)
            << "gap " << gap << ", u (" << u.x << ", " << u.y << ")";
      }
    }
  }
}

// x on the sphere's surface: no cone and no visible cap, and float rounding decides whether x is
// just inside or just outside, so neither the integral nor the fit is meaningful. Instead: every
// density falls back to area, every sample is finite and carries nothing (a one-sided sphere
// faces nothing on its own surface), queries are finite.
TEST(SphereOnSurface, FallsBackAndCarriesNothing) {
  const dvec3 dirs[] = {kSphereDir, glm::normalize(dvec3(-1, 0.2, 0.1)), dvec3(0, 0, 1)};
  const dl::SphereLuminaire sphere{kSphereCentre, kSphereRadius, emission()};
  for (dl::SphereSampling density : kSphereDensities) {
    const LightSet lights({sphere}, {dl::TriangleSampling::Area, density});
    for (const dvec3& dir : dirs) {
      const vec3 x = vec3(d3(kSphereCentre) + double(kSphereRadius) * dir);
      const vec3 n = vec3(dir);
      EXPECT_EQ(dl::detail::effective_sampling(sphere, density, x), dl::SphereSampling::Area);
      dl::Rng rng(21, 0);
      double carried = 0;
      for (int k = 0; k < 5000; ++k) {
        const dl::LightSample s = lights.sample(0, x, n, rng.uniform2());
        ASSERT_TRUE(finite(s));
        if (s.pdf > 0) {
          carried += double(s.Le.x) * std::max(0.0, double(glm::dot(n, s.wi))) / double(s.pdf);
        }
        const glm::vec2 a = rng.uniform2();
        const vec3 w = glm::normalize(vec3(a.x - 0.5f, a.y - 0.5f, rng.uniform() - 0.5f));
        const float q = lights.pdf(0, x, n, w);
        ASSERT_TRUE(std::isfinite(q) && q >= 0.0f);
      }
      EXPECT_EQ(carried, 0.0) << to_string(density);
    }
  }
}

// --- The sun -------------------------------------------------------------------------------

class SunCone : public ::testing::TestWithParam<SunCase> {
 protected:
  void SetUp() override {
    half = GetParam().half_angle_deg * kPi / 180.0;
    sun = make_sun(GetParam().half_angle_deg);
    lights = LightSet({sun}, {});
    n = sun_normal(GetParam().tilt);
    chart = cone_chart(kSunDir, 2.0 * std::sin(0.5 * half) * std::sin(0.5 * half));
    name = GetParam().name;
  }
  double half = 0;
  dl::SunLuminaire sun{};
  LightSet lights;
  vec3 n{0.0f};
  Chart chart;
  std::string name;
};

TEST_P(SunCone, PdfIntegratesToOne) {
  EXPECT_NEAR(sum(integrate_bins(lights, 0, vec3(0.0f), n, chart)), 1.0, 0.01);
}

// The density is constant; a direction within a few resolutions of the disc's edge may miss.
TEST_P(SunCone, SamplePdfMatchesQuery) {
  expect_consistent(
      lights, 0, vec3(0.0f), n, seed_of(name), name,
      [](const dl::LightSample& s) { return s.pdf > 0 && !s.is_delta; },
      [&](const dl::LightSample& s) {
        const double angle = 2.0 * std::asin(0.5 * glm::length(glm::normalize(d3(s.wi)) - kSunDir));
        return Allowance{angle > half - 16.0 * kEps, 1e-3};
      });
}

TEST_P(SunCone, SampledDirectionsFitThePdf) {
  expect_fits(lights, 0, vec3(0.0f), n, chart, integrate_bins(lights, 0, vec3(0.0f), n, chart), 1.0,
              seed_of(name), [](const dl::LightSample& s) { return s.pdf > 0; });
}

// A cone of uniform radiance entirely above the tangent plane: E = pi L sin^2(half) cos(theta),
// which is the irradiance times cos(theta).
TEST_P(SunCone, IrradianceMatchesClosedForm) {
  const double expected = 1000.0 * std::cos(GetParam().tilt);
  expect_irradiance(irradiance(lights, 0, vec3(0.0f), n, 50000, seed_of(name)), expected, name);
}

INSTANTIATE_TEST_SUITE_P(Configurations, SunCone, ::testing::ValuesIn(kSunCases),
                         [](const auto& p) { return std::string(p.param.name); });

// A delta direction: the discrete probability 1, no density anywhere, E cos(theta) exactly.
TEST(SunDelta, IsADiscreteDirection) {
  const LightSet lights({make_sun(0.0)}, {});
  dl::Rng rng(31, 0);
  for (double tilt : {0.0, 0.7, 1.5, 1.7}) {
    const vec3 n = sun_normal(tilt);
    for (int k = 0; k < 100; ++k) {
      const dl::LightSample s = lights.sample(0, vec3(0.0f), n, rng.uniform2());
      EXPECT_TRUE(s.is_delta);
      EXPECT_EQ(s.pdf, 1.0f);
      EXPECT_EQ(s.wi, vec3(kSunDir));
      EXPECT_EQ(s.Le, vec3(1000.0f));
      EXPECT_EQ(lights.pdf(0, vec3(0.0f), n, s.wi), 0.0f);
    }
    const Estimate e = irradiance(lights, 0, vec3(0.0f), n, 100, 32);
    EXPECT_NEAR(e.mean, 1000.0 * std::max(0.0, double(glm::dot(n, vec3(kSunDir)))), 1e-3);
    EXPECT_LT(e.se, 1e-5);  // every sample the same
  }
}

// --- can_contribute against brute force ----------------------------------------------------

double uniform(dl::Rng& rng) {
  return double(rng.uniform());
}

dvec3 random_unit(dl::Rng& rng) {
  const double z = 1.0 - 2.0 * uniform(rng), phi = 2.0 * kPi * uniform(rng);
  const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {s * std::cos(phi), s * std::sin(phi), z};
}

dvec3 random_in_box(dl::Rng& rng, double half) {
  const double a = uniform(rng), b = uniform(rng), c = uniform(rng);
  return {half * (2.0 * a - 1.0), half * (2.0 * b - 1.0), half * (2.0 * c - 1.0)};
}

// The decision of every accepted configuration is at least this far (in a cosine) from flipping;
// nearer ones are rejected, so that neither direction can be flaky.
constexpr double kMargin = 1e-4;

// Triangles: "some point strictly above the tangent plane, and (two-sided or) facing x", over
// the vertices, points along the edges and an interior grid. (The signs are exact: n.(p - x) is
// linear, so its maximum over the triangle is at a vertex, and N.(x - p) has one sign.)
TEST(CanContribute, TrianglesAgreeWithBruteForce) {
  dl::Rng rng(41, 0);
  int yes = 0, yes_behind = 0, below = 0, behind = 0, rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const dvec3 a = random_in_box(rng, 1), b = random_in_box(rng, 1), c = random_in_box(rng, 1);
    const bool two_sided = trial % 2 == 1;
    const dl::TriangleLuminaire tri = make_triangle(a, b, c, emission(0.0f, two_sided));
    if (!(tri.area > 1e-3f)) continue;
    // Close to the triangle now and then: within 0.05 of its centroid.
    const dvec3 x =
        trial % 5 == 0 ? (a + b + c) / 3.0 + random_in_box(rng, 0.05) : random_in_box(rng, 2);
    const vec3 xf(x), nf(random_unit(rng));
    const std::vector<dvec3> v = vertices(tri);
    const dvec3 N = d3(tri.normal);
    double above = -2, facing = -2;
    constexpr int k = 24;
    for (int i = 0; i <= k; ++i) {
      for (int j = 0; i + j <= k; ++j) {
        const dvec3 p = v[0] + (v[1] - v[0]) * (double(i) / k) + (v[2] - v[0]) * (double(j) / k);
        const dvec3 w = glm::normalize(p - d3(xf));
        above = std::max(above, glm::dot(d3(nf), w));
        facing = std::max(facing, -glm::dot(N, w));
      }
    }
    if (std::abs(above) < kMargin || std::abs(facing) < kMargin) {
      ++rejected;
      continue;
    }
    const bool expected = above > 0 && (two_sided || facing > 0);
    if (expected) {
      ++yes;
      yes_behind += facing < 0;
    } else {
      ++(above > 0 ? behind : below);
    }
    const LightSet lights({tri}, {});
    ASSERT_EQ(lights.can_contribute(0, xf, nf), expected)
        << "trial " << trial << (two_sided ? " (two-sided)" : "") << ": brute-force max n.w "
        << above << ", max facing " << facing;
  }
  EXPECT_GT(yes, 500);
  EXPECT_GT(yes_behind, 200);  // two-sided, seen from behind
  EXPECT_GT(below, 300);
  EXPECT_GT(behind, 200);  // one-sided, seen from behind, partly above the plane
  EXPECT_LT(rejected, 20);
}

// The maximum of f over the unit sphere: over a Fibonacci sphere of `unit` points, then refined
// about the best one by grids shrinking fivefold, eight times (the functions maximized here have
// one maximum, and are smooth about it), to far below kMargin.
template <typename F>
double sphere_max(const std::vector<dvec3>& unit, F f) {
  double best = -1e30;
  dvec3 arg = unit[0];
  for (const dvec3& u : unit) {
    const double v = f(u);
    if (v > best) {
      best = v;
      arg = u;
    }
  }
  double step = 0.05;  // beyond the points' spacing
  for (int round = 0; round < 8; ++round, step /= 5) {
    dvec3 t, b;
    basis(arg, t, b);
    const dvec3 centre = arg;
    for (int i = -10; i <= 10; ++i) {
      for (int j = -10; j <= 10; ++j) {
        const dvec3 u = glm::normalize(centre + (t * double(i) + b * double(j)) * (step / 10));
        const double v = f(u);
        if (v > best) {
          best = v;
          arg = u;
        }
      }
    }
  }
  return best;
}

// Spheres: "some point strictly above the tangent plane and some point facing x" (which for a
// sphere is the same as a point doing both: the cap facing x is what the cone of directions
// towards the sphere sees), over points of the sphere.
TEST(CanContribute, SpheresAgreeWithBruteForce) {
  constexpr int kPoints = 10000;  // about 0.035 rad apart
  std::vector<dvec3> unit(kPoints);
  for (int i = 0; i < kPoints; ++i) {
    const double z = 1.0 - (i + 0.5) * 2.0 / kPoints, phi = i * kPi * (3.0 - std::sqrt(5.0));
    const double s = std::sqrt(1.0 - z * z);
    unit[i] = {s * std::cos(phi), s * std::sin(phi), z};
  }
  dl::Rng rng(42, 0);
  int yes = 0, below = 0, inside = 0, rejected = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const dl::SphereLuminaire sph{vec3(random_in_box(rng, 1)), float(0.05 + 0.95 * uniform(rng)),
                                  emission()};
    const dvec3 c = d3(sph.center);
    const double r = sph.radius;
    // Now and then x near the sphere (inside it, a quarter of those times).
    const vec3 xf(trial % 4 == 0 ? c + random_in_box(rng, 1.5 * r) : random_in_box(rng, 2.5));
    const vec3 nf(random_unit(rng));
    const dvec3 x = d3(xf), n = d3(nf);
    const double above = sphere_max(
        unit, [&](const dvec3& u) { return glm::dot(n, glm::normalize(c + r * u - x)); });
    const double facing = sphere_max(
        unit, [&](const dvec3& u) { return -glm::dot(u, glm::normalize(c + r * u - x)); });
    if (std::abs(above) < kMargin || std::abs(facing) < kMargin) {
      ++rejected;
      continue;
    }
    const bool expected = above > 0 && facing > 0;
    ++(expected ? yes : facing < 0 ? inside : below);
    const LightSet lights({sph}, {});
    ASSERT_EQ(lights.can_contribute(0, xf, nf), expected)
        << "trial " << trial << ": brute-force max n.w " << above << ", max facing " << facing;
  }
  EXPECT_GT(yes, 80);
  EXPECT_GT(below, 80);
  EXPECT_GT(inside, 10);
  EXPECT_LT(rejected, 20);
}

// The sun: some direction of its cone strictly above the tangent plane, over the cone's axis,
// rings and boundary circle (the delta: the one direction). A third of the normals are drawn
// where the cone decides: within a few half-angles of perpendicular to the sun.
TEST(CanContribute, SunAgreesWithBruteForce) {
  std::vector<std::pair<double, double>> circle(1024);  // (cos, sin) about the axis
  for (std::size_t j = 0; j < circle.size(); ++j) {
    const double phi = 2 * kPi * double(j) / double(circle.size());
    circle[j] = {std::cos(phi), std::sin(phi)};
  }
  dl::Rng rng(43, 0);
  int yes = 0, no = 0, by_cone = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    const double half_deg = trial % 4 == 0 ? 0.0 : 15.0 * uniform(rng);
    const double half = half_deg * kPi / 180;
    const dl::SunLuminaire sun = make_sun(half_deg);
    const dvec3 axis = d3(sun.direction);
    dvec3 t, b;
    basis(axis, t, b);
    dvec3 n = random_unit(rng);
    if (trial % 3 == 0) {
      const double elevation = (2.0 * uniform(rng) - 1.5) * std::max(half, 1e-3);  // n.axis = sin
      const double phi = 2 * kPi * uniform(rng);
      n = axis * std::sin(elevation) +
          (t * std::cos(phi) + b * std::sin(phi)) * std::cos(elevation);
    }
    const vec3 nf(n);
    double above = glm::dot(d3(nf), axis);
    for (int i = 1; i <= 4 && half > 0; ++i) {
      const double th = half * i / 4;
      for (const auto& [c, s] : circle) {
        const dvec3 w = axis * std::cos(th) + (t * c + b * s) * std::sin(th);
        above = std::max(above, glm::dot(d3(nf), w));
      }
    }
    if (std::abs(above) < kMargin) continue;
    (above > 0 ? yes : no) += 1;
    by_cone += above > 0 && glm::dot(d3(nf), axis) < 0;  // the disc rises above the horizon
    const LightSet lights({sun}, {});
    ASSERT_EQ(lights.can_contribute(0, vec3(0.0f), nf), above > 0)
        << "trial " << trial << ": half angle " << half_deg << ", brute-force max " << above;
  }
  EXPECT_GT(yes, 300);
  EXPECT_GT(no, 300);
  EXPECT_GT(by_cone, 50);
}

// Degenerate cases decided exactly: x inside a sphere, x behind a one-sided triangle.
TEST(CanContribute, InsideASphereOrBehindATriangleIsFalse) {
  const LightSet lights(
      {dl::SphereLuminaire{kSphereCentre, kSphereRadius, emission()}, placed_triangle()}, {});
  dl::Rng rng(44, 0);
  for (int k = 0; k < 200; ++k) {
    const vec3 n(random_unit(rng));
    EXPECT_FALSE(lights.can_contribute(0, kSphereCentre, n));
    EXPECT_FALSE(lights.can_contribute(
        0, vec3(d3(kSphereCentre) + 0.9 * double(kSphereRadius) * kSphereDir), n));
    EXPECT_FALSE(lights.can_contribute(1, vec3(place({0.3, 0.3, -1e-3})), n));
  }
}

// The float path's own atan2 and sincos (sampling_math.h) against the double library's, over
// their whole domains, tiny arguments included: the bounds their comments state.
TEST(SamplingMath, PolynomialAtan2AndSincosKeepTheirBounds) {
  double worst_atan = 0, worst_sin = 0, worst_cos = 0;
  for (int i = 0; i <= 20000; ++i) {
    const double t = 0.5 * std::numbers::pi * i / 20000.0;
    const float tf = static_cast<float>(t);
    float s, c;
    dl::detail::sincos_quadrant(tf, s, c);
    if (tf > 0) worst_sin = std::max(worst_sin, std::abs(double(s) - std::sin(double(tf))) / std::sin(double(tf)));
    worst_cos = std::max(worst_cos, std::abs(double(c) - std::cos(double(tf))));
    for (float x : {-3.0f, -1.0f, -1e-3f, 0.0f, 1e-6f, 0.5f, 1.0f, 4.0f}) {
      const float y = static_cast<float>(std::tan(t) * (x == 0 ? 1.0 : std::abs(double(x))));
      if (!std::isfinite(y)) continue;
      const double exact = std::atan2(double(y), double(x));
      if (exact > 0)
        worst_atan = std::max(worst_atan, std::abs(double(dl::detail::atan2_nonnegative(y, x)) - exact) / exact);
    }
  }
  for (float tiny : {1e-30f, 1e-12f, 1e-6f}) {
    float s, c;
    dl::detail::sincos_quadrant(tiny, s, c);
    EXPECT_FLOAT_EQ(s, tiny);
    EXPECT_FLOAT_EQ(c, 1.0f);
    EXPECT_FLOAT_EQ(dl::detail::atan2_nonnegative(tiny, 1.0f), tiny);
  }
  EXPECT_EQ(dl::detail::atan2_nonnegative(0.0f, 0.0f), 0.0f);
  EXPECT_LT(worst_atan, 2.5e-7);
  EXPECT_LT(worst_sin, 2e-7);
  EXPECT_LT(worst_cos, 1.5e-7);
}

// The azimuth of every sampler (sincos_turn: a quadrant, then sincos_quadrant) against the double
// library's cos and sin of 2 pi u, over [0, 1) and at each quadrant's edges.
TEST(SamplingMath, SincosOfATurnKeepsItsBound) {
  double worst = 0;
  auto check = [&](float u) {
    float c, s;
    dl::detail::sincos_turn(u, c, s);
    const double phi = 2.0 * std::numbers::pi * double(u);
    worst = std::max({worst, std::abs(double(c) - std::cos(phi)), std::abs(double(s) - std::sin(phi))});
  };
  for (int i = 0; i < 40000; ++i) check(static_cast<float>(i / 40000.0));
  for (float edge : {0.25f, 0.5f, 0.75f, 1.0f})
    for (float u : {std::nextafter(edge, 0.0f), edge})
      if (u < 1.0f) check(u);
  check(0x1.fffffep-1f);
  EXPECT_LT(worst, 1e-6);  // float's phi = 2 pi u itself is only within 4e-7 of the exact angle
}


// The concentric map is uniform on the disc: a regular grid of u puts as many points in each of
// 8 rings of equal area times 8 sectors, up to the grid's cells cut by the bins' edges; its
// azimuths are unit, its squared radii in [0, 1).
TEST(ConcentricDisc, IsUniformOnTheDisc) {
  constexpr int m = 512, bins = 8;
  std::vector<int> count(bins * bins, 0);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      const dl::detail::DiscPoint d = dl::detail::concentric_disc({(i + 0.5f) / m, (j + 0.5f) / m});
      ASSERT_GE(d.r2, 0.0f);
      ASSERT_LT(d.r2, 1.0f);
      ASSERT_NEAR(double(d.cos_phi) * double(d.cos_phi) + double(d.sin_phi) * double(d.sin_phi), 1.0, 1e-6);
      const double phi = std::atan2(double(d.sin_phi), double(d.cos_phi)) + std::numbers::pi;  // [0, 2 pi]
      const int ring = std::min(bins - 1, static_cast<int>(d.r2 * bins));
      const int sector = std::min(bins - 1, static_cast<int>(phi / (2 * std::numbers::pi) * bins));
      ++count[ring * bins + sector];
    }
  // A bin holds 4096 cells, and its edges cross about 256: 5 % is what the cut cells can move.
  for (int k = 0; k < bins * bins; ++k) EXPECT_NEAR(count[k], m * m / (bins * bins), 0.05 * m * m / (bins * bins)) << "bin " << k;
}

// What the concentric map is for: an integrand that varies smoothly over the disc (the receiver's
// cosine across a sphere's cone), sampled with 64 Sobol points per pixel at 4000 pixels (each
// its own scramble and its own gradient), errs less than with the polar map (u.x to r^2, u.y to
// the azimuth), whose r = sqrt(u.x) has no bounded derivative at the centre (0.29x measured).
// Both are unbiased: the integrand's mean over the disc is 1.
TEST(ConcentricDisc, LowersTheErrorOfASmoothIntegrand) {
  const auto mse = [](bool concentric) {
    dl::Sampler s(dl::SamplerType::Sobol, 11);
    dl::Rng gradients(3, 0);
    const int n = 64, pixels = 4000;
    double se = 0, sum_err = 0;
    for (int q = 0; q < pixels; ++q) {
      const double alpha = 2 * std::numbers::pi * double(gradients.uniform());
      double sum = 0;
      for (int i = 0; i < n; ++i) {
        s.start_pixel_sample(static_cast<std::uint64_t>(q), static_cast<std::uint32_t>(i));
        const glm::vec2 u = s.get2d();
        double r2, cp, sp;
        if (concentric) {
          const dl::detail::DiscPoint d = dl::detail::concentric_disc(u);
          r2 = d.r2, cp = d.cos_phi, sp = d.sin_phi;
        } else {
          r2 = u.x, cp = std::cos(2 * std::numbers::pi * double(u.y)), sp = std::sin(2 * std::numbers::pi * double(u.y));
        }
        sum += 1.0 + std::sqrt(r2) * (cp * std::cos(alpha) + sp * std::sin(alpha));
      }
      const double err = sum / n - 1.0;
      se += err * err / pixels;
      sum_err += err;
    }
    EXPECT_NEAR(sum_err / pixels, 0.0, 4.0 * std::sqrt(se / pixels)) << (concentric ? "concentric" : "polar");
    return se;
  };
  const double polar = mse(false), concentric = mse(true);
  EXPECT_LT(concentric, 0.5 * polar) << "concentric " << concentric << " against polar " << polar;
}

// --- Lanes: four samples at once are the scalar samples to the bit

// The same float, sign of zero and all.
::testing::AssertionResult same_bits(float a, float b) {
  if (std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << a << " against " << b;
}
::testing::AssertionResult same_sample(const dl::LightSample& a, const dl::LightSample& b) {
  const float fa[] = {a.point.x, a.point.y, a.point.z, a.normal.x, a.normal.y, a.normal.z, a.wi.x, a.wi.y,
                      a.wi.z, a.distance, a.Le.x, a.Le.y, a.Le.z, a.pdf};
  const float fb[] = {b.point.x, b.point.y, b.point.z, b.normal.x, b.normal.y, b.normal.z, b.wi.x, b.wi.y,
                      b.wi.z, b.distance, b.Le.x, b.Le.y, b.Le.z, b.pdf};
  for (std::size_t k = 0; k < std::size(fa); ++k)
    if (!same_bits(fa[k], fb[k])) return ::testing::AssertionFailure() << "field " << k << ": " << fa[k] << " against " << fb[k];
  if (a.is_delta != b.is_delta) return ::testing::AssertionFailure() << "is_delta";
  return ::testing::AssertionSuccess();
}

// Spheres of radii 1e-3 to 10, points from on the sphere (and inside: the area fallback, per
// lane) to 1e4 radii away, numbers at the square's corners and edges as well as inside, every
// kind of emission.
TEST(SphereLanes, AreTheScalarSamplesToTheBit) {
  dl::Rng rng(2026, 12);
  const float distances[] = {0.5f, 1.0f, 1.00001f, 1.001f, 1.5f, 3.0f, 40.0f, 1e4f};
  const glm::vec2 corners[] = {{0, 0}, {0.5f, 0.5f}, {0.9999999f, 0.9999999f}, {0, 0.9999999f}, {0.25f, 0.75f}};
  int compared = 0, fallbacks = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    dl::SphereLuminaire s{};
    s.center = vec3(rng.uniform2(), rng.uniform()) * 10.0f - 5.0f;
    s.radius = std::pow(10.0f, -3.0f + 4.0f * rng.uniform());
    s.emission.radiance = vec3(1.0f, 2.0f, 0.5f);
    s.emission.exponent = trial % 3 == 1 ? 4.0f : 0.0f;
    s.emission.two_sided = trial % 5 == 2;
    glm::vec3 x[4];
    glm::vec2 u[4];
    for (int k = 0; k < 4; ++k) {
      const glm::vec2 a = rng.uniform2();
      const float z = 1.0f - 2.0f * a.x, r = std::sqrt(std::max(0.0f, 1.0f - z * z));
      const vec3 dir(r * std::cos(6.2831853f * a.y), r * std::sin(6.2831853f * a.y), z);
      const float d = trial % 2 ? distances[(trial / 2 + k) % std::size(distances)]
                                : std::pow(10.0f, 4.0f * rng.uniform());
      x[k] = s.center + dir * (s.radius * d);
      u[k] = trial % 7 == 0 ? corners[(trial + k) % std::size(corners)] : rng.uniform2();
    }
    dl::detail::LightSample4 lanes;
    dl::detail::sample_solid_angle4(s, x, u, lanes);
    for (int k = 0; k < 4; ++k) {
      const dl::LightSample one = dl::detail::sample_sphere(s, dl::SphereSampling::SolidAngle, x[k], u[k]);
      ASSERT_TRUE(same_sample(lanes.get(k), one)) << "trial " << trial << ", lane " << k << ", radius "
                                              << s.radius << ", distance " << glm::length(x[k] - s.center);
      ++compared;
      fallbacks += dl::detail::effective_sampling(s, dl::SphereSampling::SolidAngle, x[k]) ==
                   dl::SphereSampling::Area;
    }
  }
  EXPECT_EQ(compared, 12000);
  EXPECT_GT(fallbacks, 100) << "the inside lanes were not exercised";
}

// Triangles of edges 1e-4 to 10, points from on the triangle's plane and next to a vertex (the
// double view, the area fallback) to 1e3 edges away, in front and behind, each lane with its own
// density, every kind of emission; and the same lanes each with a triangle of its own.
TEST(TriangleLanes, AreTheScalarSamplesToTheBit) {
  dl::Rng rng(2026, 13);
  const dl::TriangleSampling kinds[] = {dl::TriangleSampling::Spherical, dl::TriangleSampling::Area,
                                        dl::TriangleSampling::Spherical, dl::TriangleSampling::UnitTriangle};
  int compared = 0, in_double = 0, fallback = 0, gathered = 0;
  std::vector<dl::TriangleLuminaire> earlier;  // the last trials' triangles
  for (int trial = 0; trial < 4000; ++trial) {
    const float size = std::pow(10.0f, -4.0f + 5.0f * rng.uniform());
    const vec3 p0 = vec3(rng.uniform2(), rng.uniform()) * 4.0f - 2.0f;
    const vec3 p1 = p0 + (vec3(rng.uniform2(), rng.uniform()) - 0.5f) * size;
    const vec3 p2 = p0 + (vec3(rng.uniform2(), rng.uniform()) - 0.5f) * size;
    dl::TriangleLuminaire t{};
    t.p0 = p0;
    t.e1 = p1 - p0;
    t.e2 = p2 - p0;
    const vec3 c = glm::cross(t.e1, t.e2);
    if (!(glm::length(c) > 0.0f)) continue;
    t.normal = glm::normalize(c);
    t.area = 0.5f * glm::length(c);
    t.emission.radiance = vec3(3.0f, 1.0f, 2.0f);
    t.emission.exponent = trial % 3 == 1 ? 2.0f : 0.0f;
    t.emission.two_sided = trial % 4 == 3;
    glm::vec3 x[4];
    glm::vec2 u[4];
    dl::TriangleSampling kind[4];
    for (int k = 0; k < 4; ++k) {
      const vec3 centroid = p0 + (t.e1 + t.e2) / 3.0f;
      const glm::vec2 a = rng.uniform2();
      const float z = 1.0f - 2.0f * a.x, r = std::sqrt(std::max(0.0f, 1.0f - z * z));
      const vec3 dir(r * std::cos(6.2831853f * a.y), r * std::sin(6.2831853f * a.y), z);
      switch ((trial + k) % 4) {
        case 0: x[k] = centroid + dir * (size * std::pow(10.0f, 3.0f * rng.uniform())); break;
        case 1: x[k] = p1 + dir * (size * 1e-4f); break;                     // at a vertex
        case 2: x[k] = centroid + t.e1 * 0.1f + t.normal * (size * 1e-6f); break;  // on the plane
        default: x[k] = centroid + t.normal * (size * (0.01f + rng.uniform())); break;
      }
      u[k] = rng.uniform2();
      if (trial % 9 == 0) u[k] = glm::vec2(k == 0 ? 0.0f : 0.9999999f, k == 1 ? 0.0f : 0.5f);
      kind[k] = kinds[(trial / 4 + k) % 4];
    }
    dl::detail::LightSample4 lanes;
    dl::detail::sample_triangle4(t, kind, x, u, lanes);
    for (int k = 0; k < 4; ++k) {
      const dl::LightSample one = dl::detail::sample_triangle(t, kind[k], x[k], u[k]);
      ASSERT_TRUE(same_sample(lanes.get(k), one)) << "trial " << trial << ", lane " << k << ", size " << size
                                              << ", " << to_string(kind[k]);
      ++compared;
      if (kind[k] == dl::TriangleSampling::Spherical) {
        double omega = 0;
        const auto used = dl::detail::effective_sampling(t, kind[k], x[k], &omega);
        fallback += used == dl::TriangleSampling::Area;
        in_double += used == dl::TriangleSampling::Spherical && (omega < 1e-6 || omega > 3.1415);
      }
    }
    // The same points with a triangle of its own in each lane (the union's four choices): this
    // one in two lanes, earlier trials' (other sizes and emissions) in the others.
    earlier.push_back(t);
    if (earlier.size() < 3) continue;
    if (earlier.size() > 3) earlier.erase(earlier.begin());
    const dl::TriangleLuminaire* const own[4] = {&earlier[2], &earlier[0], &earlier[2], &earlier[1]};
    dl::detail::sample_triangle4(own, kind, x, u, lanes);
    for (int k = 0; k < 4; ++k) {
      const dl::LightSample one = dl::detail::sample_triangle(*own[k], kind[k], x[k], u[k]);
      ASSERT_TRUE(same_sample(lanes.get(k), one)) << "trial " << trial << ", lane " << k << " of its own triangle, "
                                              << to_string(kind[k]);
      gathered += one.pdf > 0.0f;
    }
  }
  EXPECT_GT(compared, 15000);
  EXPECT_GT(gathered, 5000) << "too few of the lanes with their own triangles carried light";
  EXPECT_GT(fallback, 50) << "the area fallback's lanes were not exercised";
  EXPECT_GT(in_double, 50) << "the double view's lanes were not exercised";
}

// LightSet::triangle_density: the density sample() takes, `auto` resolved by the triangle's reach
// (spherical within 3 longest edges of its centroid), any other density as it is.
TEST(LightSet, TriangleDensityIsTheOneSampleTakes) {
  dl::TriangleLuminaire t{};
  t.p0 = vec3(0.0f);
  t.e1 = vec3(1.0f, 0.0f, 0.0f);
  t.e2 = vec3(0.0f, 2.0f, 0.0f);
  t.normal = vec3(0.0f, 0.0f, 1.0f);
  t.area = 1.0f;
  t.emission.radiance = vec3(1.0f);
  const vec3 centroid = (t.e1 + t.e2) / 3.0f;
  const double longest = std::sqrt(5.0);
  for (const dl::TriangleSampling s : {dl::TriangleSampling::Auto, dl::TriangleSampling::Area,
                                       dl::TriangleSampling::Spherical, dl::TriangleSampling::UnitTriangle}) {
    const dl::LightSet lights({t}, dl::SamplingOptions{s, dl::SphereSampling::SolidAngle});
    for (const double edges : {0.1, 2.9, 3.1, 100.0}) {
      const vec3 x = centroid + vec3(0.0f, 0.0f, static_cast<float>(edges * longest));
      const dl::TriangleSampling expected =
          s != dl::TriangleSampling::Auto ? s : edges < 3.0 ? dl::TriangleSampling::Spherical : dl::TriangleSampling::Area;
      EXPECT_EQ(lights.triangle_density(0, x), expected) << to_string(s) << " at " << edges << " edges";
    }
  }
}

// The per-light loop's tests of four points at once: can_contribute4 and auto_spherical4 give
// can_contribute's and resolve_auto's answers lane by lane, for one- and two-sided triangles,
// points in front, behind and on the plane, normals every way.
TEST(TriangleLanes, TestsAreTheScalarTests) {
  dl::Rng rng(2026, 15);
  int compared = 0, contributing = 0, spherical = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    dl::TriangleLuminaire t{};
    t.p0 = vec3(rng.uniform2(), rng.uniform()) * 2.0f - 1.0f;
    t.e1 = vec3(rng.uniform2(), rng.uniform()) - 0.5f;
    t.e2 = vec3(rng.uniform2(), rng.uniform()) - 0.5f;
    const vec3 c = glm::cross(t.e1, t.e2);
    if (!(glm::length(c) > 0.0f)) continue;
    t.normal = glm::normalize(c);
    t.area = 0.5f * glm::length(c);
    t.emission.two_sided = trial % 3 == 0;
    const glm::vec4 reach = dl::detail::auto_reach(t);
    glm::vec3 x[4], n[4];
    for (int k = 0; k < 4; ++k) {
      x[k] = (trial + k) % 5 == 0 ? t.p0 + 0.3f * t.e1 + 0.3f * t.e2  // on the plane
                                  : vec3(rng.uniform2(), rng.uniform()) * 6.0f - 3.0f;
      n[k] = glm::normalize(vec3(rng.uniform2(), rng.uniform()) - 0.5f);
    }
    const int lanes = dl::detail::can_contribute4(t, dl::detail::gather4(x), dl::detail::gather4(n));
    const int near = dl::detail::auto_spherical4(reach, dl::detail::gather4(x));
    for (int k = 0; k < 4; ++k) {
      const bool one = dl::detail::can_contribute(t, x[k], n[k]);
      ASSERT_EQ((lanes >> k & 1) != 0, one) << "trial " << trial << ", lane " << k;
      ASSERT_EQ((near >> k & 1) != 0, dl::detail::resolve_auto(reach, dl::TriangleSampling::Auto, x[k]) ==
                                           dl::TriangleSampling::Spherical)
          << "trial " << trial << ", lane " << k;
      ++compared;
      contributing += one;
      spherical += near >> k & 1;
    }
  }
  EXPECT_GT(compared, 10000);
  EXPECT_GT(contributing, 1000);
  EXPECT_LT(contributing, compared - 1000);
  EXPECT_GT(spherical, 500);
  EXPECT_LT(spherical, compared - 500);
}

// Cones of half-angles from the sun's 0.27 degrees to 60 degrees about random axes (both signs
// of z: the basis' two branches), numbers at the square's corners and edges as well as inside.
TEST(SunLanes, AreTheScalarDirectionsToTheBit) {
  dl::Rng rng(2026, 14);
  const float omcs[] = {1.1e-5f, 1e-3f, 0.05f, 0.5f};
  int compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const glm::vec2 a = rng.uniform2();
    const float z = 1.0f - 2.0f * a.x, r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    const vec3 axis = glm::normalize(vec3(r * std::cos(6.2831853f * a.y), r * std::sin(6.2831853f * a.y), z));
    const float omc = omcs[trial % 4];
    glm::vec2 u[4];
    for (int k = 0; k < 4; ++k)
      u[k] = trial % 7 == 0 ? glm::vec2(k % 2 ? 0.0f : 0.9999999f, k < 2 ? 0.5f : 0.0f) : rng.uniform2();
    const dl::detail::V4 lanes = dl::detail::sample_cone4(axis, omc, dl::detail::f4{u[0].x, u[1].x, u[2].x, u[3].x},
                                                          dl::detail::f4{u[0].y, u[1].y, u[2].y, u[3].y});
    for (int k = 0; k < 4; ++k) {
      const vec3 one = dl::detail::sample_cone(axis, omc, u[k]);
      const vec3 lane = dl::detail::lane(lanes, k);
      for (int c = 0; c < 3; ++c)
        ASSERT_TRUE(same_bits(lane[c], one[c])) << "trial " << trial << ", lane " << k << ", coordinate " << c;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 12000);
}

}  // namespace
