// The per-light estimator against closed forms: Lambert's polygon formula for a square luminaire,
// the irradiance of a sphere, and the sun; agreement within 4 standard errors of the samples.

#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include <gtest/gtest.h>

#include "test_support.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace {

constexpr double kPi = std::numbers::pi;

// Lambert (1760): irradiance at x (unit normal n) from a polygon of uniform radiance L,
// E = L/2 * |sum_i gamma_i n . unit(R_i x R_i+1)|, R_i the unit vectors to the vertices.
double lambert_irradiance(const std::vector<glm::dvec3>& polygon, const glm::dvec3& x,
                          const glm::dvec3& n, double L) {
  double sum = 0;
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const glm::dvec3 a = glm::normalize(polygon[i] - x);
    const glm::dvec3 b = glm::normalize(polygon[(i + 1) % polygon.size()] - x);
    const double gamma = std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0));
    sum += gamma * glm::dot(n, glm::normalize(glm::cross(a, b)));
  }
  return 0.5 * L * std::abs(sum);
}

struct Estimate {
  double mean = 0, standard_error = 0;
};

constexpr dl::SamplerType kSamplers[] = {dl::SamplerType::Independent, dl::SamplerType::Sobol};
constexpr int kReplicates = 16;

// The mean and standard error of `count` per-light estimates of the red channel at (x, n). With
// the sobol sampler the samples are kReplicates independently scrambled replicates (pixels) of
// count / kReplicates points each, and the standard error is that of the replicate means: the
// points of one replicate are not independent, and their sample variance says nothing of the
// error of their mean.
Estimate estimate(const dl::Scene& scene, const dl::Material& m, const glm::vec3& x,
                  const glm::vec3& n, int count, std::uint64_t seed, dl::SamplerType type) {
  const dltest::PhongPoint sp(x, n, n, m);
  std::uint64_t rays = 0;
  if (type == dl::SamplerType::Independent) {
    double sum = 0, sum2 = 0;
    for (int i = 0; i < count; ++i) {
      dl::Sampler sampler(dl::Rng(seed, static_cast<std::uint64_t>(i)));
      const double v = dl::estimate_direct_per_light(scene, sp, sampler, rays).x;
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / count;
    const double var = (sum2 / count - mean * mean) * count / (count - 1);
    return {mean, std::sqrt(var / count)};
  }
  dl::Sampler sampler(type, seed);
  const int per_replicate = count / kReplicates;
  double sum = 0, sum2 = 0;
  for (int r = 0; r < kReplicates; ++r) {
    double replicate = 0;
    for (int i = 0; i < per_replicate; ++i) {
      sampler.start_pixel_sample(static_cast<std::uint64_t>(r), static_cast<std::uint32_t>(i));
      replicate += double(dl::estimate_direct_per_light(scene, sp, sampler, rays).x);
    }
    replicate /= per_replicate;
    sum += replicate;
    sum2 += replicate * replicate;
  }
  const double mean = sum / kReplicates;
  const double var = (sum2 / kReplicates - mean * mean) * kReplicates / (kReplicates - 1);
  return {mean, std::sqrt(var / kReplicates)};
}

const char* name(dl::SamplerType t) { return t == dl::SamplerType::Sobol ? "sobol" : "independent"; }

dl::TriangleMesh quad(const glm::vec3& c, const glm::vec3& e1, const glm::vec3& e2) {
  dl::TriangleMesh m;
  m.positions = {c, c + e1, c + e1 + e2, c + e2};
  m.indices = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// A Lambertian floor point under one square luminaire facing down: L_o = albedo / pi * E.
TEST(DirectLighting, SquareLuminaireMatchesLambertsFormula) {
  const float L = 10.0f, albedo = 0.6f;
  dl::SceneDescription d;
  d.meshes.push_back(quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0}));
  // Corner (-0.5, 1, -0.5), edges chosen so that edge1 x edge2 points down (-y).
  dl::TriangleMesh light = quad({-0.5f, 1.0f, -0.5f}, {1, 0, 0}, {0, 0, 1});
  light.emission.radiance = glm::vec3(L);
  d.meshes.push_back(light);
  const dl::Scene scene(d);
  ASSERT_EQ(scene.lights().size(), 2u);
  dl::Material m;
  m.albedo = glm::vec3(albedo);
  const std::vector<glm::dvec3> polygon = {
      {-0.5, 1, -0.5}, {0.5, 1, -0.5}, {0.5, 1, 0.5}, {-0.5, 1, 0.5}};
  const glm::vec3 points[] = {{0, 0, 0}, {0.3f, 0, -0.2f}, {1.5f, 0, 1.2f}, {-1.9f, 0, 0.1f}};
  std::uint64_t seed = 1;
  for (const glm::vec3& x : points) {
    const double expected =
        double(albedo) / kPi * lambert_irradiance(polygon, glm::dvec3(x), {0, 1, 0}, L);
    for (dl::SamplerType type : kSamplers) {
      const Estimate e = estimate(scene, m, x, {0, 1, 0}, 20000, seed++, type);
      EXPECT_NEAR(e.mean, expected, 4 * e.standard_error)
          << name(type) << " at (" << x.x << ", " << x.y << ", " << x.z << "), expected " << expected;
      EXPECT_GT(e.standard_error, 0.0) << name(type);
      EXPECT_LT(e.standard_error, 0.02 * expected) << name(type);  // the power to see a bias
    }
  }
}

// The densities are the estimator's, not the scene's: one Scene, DirectLightings with each
// triangle density, each unbiased against Lambert's formula, each drawing its own points.
TEST(DirectLighting, DensitiesAreTheEstimatorsOwn) {
  dl::SceneDescription d;
  dl::TriangleMesh light = quad({-0.5f, 1.0f, -0.5f}, {1, 0, 0}, {0, 0, 1});
  light.emission.radiance = glm::vec3(2.0f);
  d.meshes.push_back(light);
  const dl::Scene scene(d);
  const dl::Material m;  // albedo 0.5
  const dltest::PhongPoint sp({0.2f, 0, 0.1f}, {0, 1, 0}, {0, 1, 0}, m);
  const std::vector<glm::dvec3> polygon = {
      {-0.5, 1, -0.5}, {0.5, 1, -0.5}, {0.5, 1, 0.5}, {-0.5, 1, 0.5}};
  const double expected = 0.5 / kPi * lambert_irradiance(polygon, {0.2, 0, 0.1}, {0, 1, 0}, 2.0);
  std::vector<float> first;  // each density's first estimate, from the same numbers
  for (dl::TriangleSampling t : {dl::TriangleSampling::Area, dl::TriangleSampling::UnitTriangle,
                                 dl::TriangleSampling::Spherical, dl::TriangleSampling::Auto}) {
    dl::EstimatorOptions o;
    o.mode = dl::EstimatorMode::PerLight;
    o.densities.triangles = t;
    const dl::DirectLighting direct(scene, o);
    EXPECT_EQ(direct.lights().options().triangles, t);
    EXPECT_EQ(&direct.lights()[0], &scene.lights()[0]) << "the luminaires are shared, not copied";
    double sum = 0, sum2 = 0;
    std::uint64_t rays = 0;
    constexpr int kCount = 20000;
    for (int i = 0; i < kCount; ++i) {
      dl::Sampler sampler(dl::Rng(3, static_cast<std::uint64_t>(i)));
      const double v = direct.estimate(sp, sampler, rays).x;
      if (i == 0) first.push_back(float(v));
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / kCount, se = std::sqrt((sum2 / kCount - mean * mean) / (kCount - 1));
    EXPECT_NEAR(mean, expected, 4 * se) << dl::to_string(t);
  }
  EXPECT_NE(first[0], first[2]) << "area and spherical drew the same point";
}

// A fully visible sphere straight above x: E = pi L sin^2(theta_max) cos(theta), theta = 0.
TEST(DirectLighting, SphereMatchesItsIrradiance) {
  const float L = 5.0f, r = 0.3f, h = 1.5f;
  dl::SceneDescription d;
  dl::Sphere s;
  s.center = {0, h, 0};
  s.radius = r;
  s.emission.radiance = glm::vec3(L);
  d.spheres.push_back(s);
  const dl::Scene scene(d);
  dl::Material m;
  m.albedo = glm::vec3(1.0f);
  const double sin2 = double(r) * double(r) / (double(h) * double(h));
  const double expected = double(L) * sin2;  // albedo / pi * pi L sin^2
  for (dl::SamplerType type : kSamplers) {
    const Estimate e = estimate(scene, m, {0, 0, 0}, {0, 1, 0}, 100000, 42, type);
    EXPECT_NEAR(e.mean, expected, 4 * e.standard_error) << name(type);
    EXPECT_GT(e.standard_error, 0.0) << name(type);
    EXPECT_LT(e.standard_error, 0.02 * expected) << name(type);
  }
}

// The sun: a delta direction gives E cos(theta) exactly; a finite disc within a small tolerance.
TEST(DirectLighting, SunGivesItsIrradianceTimesCosine) {
  for (float diameter : {0.0f, 0.53f, 10.0f}) {
    dl::SceneDescription d;
    d.sun = dl::Sun{glm::normalize(glm::vec3(1, 2, 0)), glm::vec3(1000.0f), diameter};
    const dl::Scene scene(d);
    dl::Material m;
    m.albedo = glm::vec3(1.0f);
    const double cos_theta = 2.0 / std::sqrt(5.0);
    const double expected = 1000.0 * cos_theta / kPi;
    for (dl::SamplerType type : kSamplers) {
      const Estimate e = estimate(scene, m, {0, 0, 0}, {0, 1, 0}, 20000, 7, type);
      // A delta direction is exact; a disc of uniform radiance entirely above the horizon gives
      // exactly pi L sin^2(half) cos(theta) = E cos(theta) too (the cap's irradiance).
      if (diameter == 0.0f) EXPECT_NEAR(e.mean, expected, 1e-4 * expected) << name(type);
      else EXPECT_NEAR(e.mean, expected, 4 * e.standard_error) << name(type);
    }
  }
}

// sun_rays outside [1, kMaxSunRays] is refused with a dl::Error that names it.
TEST(DirectLighting, RefusesSunRaysOutOfRange) {
  dl::SceneDescription d;
  d.sun = dl::Sun{glm::vec3(0, 1, 0), glm::vec3(1000.0f), 0.53f};
  const dl::Scene scene(d);
  for (int rays : {0, -1, dl::kMaxSunRays + 1}) {
    dl::EstimatorOptions o;
    o.sun_rays = rays;
    try {
      const dl::DirectLighting direct(scene, o);
      ADD_FAILURE() << "sun rays " << rays << " accepted";
    } catch (const dl::Error& e) {
      EXPECT_NE(std::string(e.what()).find("sun rays " + std::to_string(rays)), std::string::npos) << e.what();
    }
  }
  for (int rays : {1, dl::kMaxSunRays}) {
    dl::EstimatorOptions o;
    o.sun_rays = rays;
    EXPECT_NO_THROW(dl::DirectLighting(scene, o)) << rays;
  }
}

// Occluders block: a large quad between the floor point and the luminaire gives exactly zero.
TEST(DirectLighting, OccluderBlocksEveryShadowRay) {
  dl::SceneDescription d;
  dl::TriangleMesh light = quad({-0.5f, 1.0f, -0.5f}, {1, 0, 0}, {0, 0, 1});
  light.emission.radiance = glm::vec3(10.0f);
  d.meshes.push_back(light);
  d.meshes.push_back(quad({-3, 0.5f, -3}, {6, 0, 0}, {0, 0, 6}));
  const dl::Scene scene(d);
  dl::Material m;
  for (dl::SamplerType type : kSamplers)
    EXPECT_EQ(estimate(scene, m, {0, 0, 0}, {0, 1, 0}, 1024, 3, type).mean, 0.0) << name(type);
}

TEST(DirectLighting, PhongLobeIsNormalizedAndPeaksAtTheMirrorDirection) {
  dl::Material m;
  m.albedo = glm::vec3(0.0f);
  m.specular = glm::vec3(1.0f);
  m.exponent = 20.0f;
  const glm::vec3 n{0, 1, 0};
  const glm::vec3 wo = glm::normalize(glm::vec3(1, 1, 0));
  const glm::vec3 mirror = glm::normalize(glm::vec3(-1, 1, 0));
  const float peak = dl::PhongBsdf(m).eval(n, mirror, wo).x;
  EXPECT_NEAR(peak, (20.0 + 2.0) / (2.0 * kPi), 1e-4);
  EXPECT_LT(dl::PhongBsdf(m).eval(n, glm::normalize(glm::vec3(-1, 2, 0.3f)), wo).x, peak);
  // Normal incidence: the reflected energy integral of f cos over the hemisphere is <= 1.
  const glm::vec3 up{0, 1, 0};
  double integral = 0;
  const int k = 400;
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const double ct = (i + 0.5) / k, phi = 2 * kPi * (j + 0.5) / k;
      const double st = std::sqrt(1 - ct * ct);
      const glm::vec3 wi(float(st * std::cos(phi)), float(ct), float(st * std::sin(phi)));
      integral += double(dl::PhongBsdf(m).eval(n, wi, up).x) * ct * (2 * kPi / k) * (1.0 / k);
    }
  EXPECT_LE(integral, 1.0 + 1e-3);
  EXPECT_GT(integral, 0.9);
}

}  // namespace
