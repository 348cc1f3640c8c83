// Bsdf (bsdf.h): PhongBsdf's sampling agrees with its pdf, the pdf integrates to one, the
// sampled directions follow it (chi-square), the default sampling of a caller's Bsdf is the
// cosine-weighted hemisphere, and the reflection bound holds. And what MIS needs of a Scene: a hit
// names the luminaire it hit.
#include <directlight/bsdf.h>
#include <directlight/rng.h>
#include <directlight/scene.h>

#include <gtest/gtest.h>

#include "test_support.h"

#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

namespace {

using glm::vec3;
constexpr double kPi = std::numbers::pi;

float luminance(const vec3& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

// A caller's Bsdf that only evaluates: it samples with the library's default.
class Constant final : public dl::Bsdf {
 public:
  glm::vec3 eval(const vec3&, const vec3&, const vec3&) const override { return vec3(0.25f); }
};

const dl::Material kMaterials[] = {{"matte", vec3(0.6f), vec3(0.0f), 0.0f},
                                   {"glossy", vec3(0.3f), vec3(0.4f), 40.0f},
                                   {"mirror-like", vec3(0.05f), vec3(0.9f), 800.0f},
                                   {"black-diffuse", vec3(0.0f), vec3(0.5f), 10.0f}};

const vec3 kNormal = glm::normalize(vec3(0.2f, 1.0f, -0.3f));
const vec3 kWo = glm::normalize(vec3(0.7f, 0.5f, 0.1f));

// Directions on the sphere in equal-area bins: z = cos theta in kBins rings, kBins sectors each,
// about the world axes (the pdf is not symmetric about them, so no bin is special).
constexpr int kBins = 24;
int bin_of(const vec3& w) {
  const int ring = std::min(kBins - 1, static_cast<int>((w.z + 1.0f) * 0.5f * kBins));
  const float phi = std::atan2(w.y, w.x) + static_cast<float>(kPi);
  const int sector = std::min(kBins - 1, static_cast<int>(double(phi) / (2 * kPi) * kBins));
  return ring * kBins + sector;
}

TEST(PhongBsdf, SamplePdfMatchesQuery) {
  for (const dl::Material& m : kMaterials) {
    const dl::PhongBsdf f(m);
    dl::Rng rng(11, 1);
    for (int k = 0; k < 20000; ++k) {
      const dl::BsdfSample s = f.sample(kNormal, kWo, rng.uniform2());
      ASSERT_NEAR(glm::length(s.wi), 1.0f, 1e-5f) << m.name;
      ASSERT_GT(s.pdf, 0.0f) << m.name;
      ASSERT_NEAR(f.pdf(kNormal, s.wi, kWo), s.pdf, 1e-4f * s.pdf) << m.name << ", sample " << k;
      if (glm::dot(kNormal, s.wi) > 0) {
        ASSERT_EQ(s.f, f.eval(kNormal, s.wi, kWo)) << m.name;
      } else {
        ASSERT_EQ(s.f, vec3(0.0f)) << m.name << ": below the surface";
      }
    }
  }
}

// The pdf integrates to one over the sphere (uniform directions, stratified in z and phi) and
// the directions drawn follow it: chi-square over equal-area bins.
TEST(PhongBsdf, PdfIntegratesToOneAndSamplesFollowIt) {
  for (const dl::Material& m : kMaterials) {
    const dl::PhongBsdf f(m);
    std::vector<double> expected(kBins * kBins, 0.0), observed(kBins * kBins, 0.0);
    constexpr int kSub = 24;  // integration points per bin side
    const double cell = 4 * kPi / (kBins * kBins * kSub * kSub);
    double total = 0;
    for (int i = 0; i < kBins * kSub; ++i)
      for (int j = 0; j < kBins * kSub; ++j) {
        const double z = -1 + 2 * (i + 0.5) / (kBins * kSub), phi = 2 * kPi * (j + 0.5) / (kBins * kSub);
        const double r = std::sqrt(1 - z * z);
        const vec3 w(float(r * std::cos(phi - kPi)), float(r * std::sin(phi - kPi)), float(z));
        const double p = double(f.pdf(kNormal, w, kWo)) * cell;
        total += p;
        expected[bin_of(w)] += p;
      }
    // The lobe of exponent 800 is 0.05 rad wide: 1/24 of a ring resolves it only roughly.
    EXPECT_NEAR(total, 1.0, m.exponent > 100 ? 0.03 : 3e-3) << m.name;
    constexpr int kSamples = 200000;
    dl::Rng rng(12, 2);
    for (int k = 0; k < kSamples; ++k) observed[bin_of(f.sample(kNormal, kWo, rng.uniform2()).wi)] += 1;
    if (m.exponent > 100) continue;  // the bins' integral is too rough to test the counts against
    for (double& e : expected) e *= kSamples / total;
    EXPECT_GT(dltest::chi_square_p_value(observed, expected), 1e-4) << m.name;
  }
}

// Energy: the directional albedo integral of f cos stays at most 1 for these materials, and the
// bound() holds at every direction.
TEST(PhongBsdf, BoundHoldsEverywhere) {
  for (const dl::Material& m : kMaterials) {
    const dl::PhongBsdf f(m);
    const dl::ReflectionBound b = *f.bound();
    const vec3 mirror = 2.0f * glm::dot(kWo, kNormal) * kNormal - kWo;
    dl::Rng rng(13, 3);
    for (int k = 0; k < 20000; ++k) {
      const float z = 1 - 2 * rng.uniform(), phi = 2 * float(kPi) * rng.uniform();
      const float r = std::sqrt(std::max(0.0f, 1 - z * z));
      const vec3 wi(r * std::cos(phi), r * std::sin(phi), z);
      const float c = std::max(0.0f, glm::dot(wi, mirror));
      const float bound = b.diffuse + b.specular * std::pow(c, b.exponent);
      ASSERT_LE(luminance(f.eval(kNormal, wi, kWo)), bound * (1 + 1e-5f) + 1e-30f) << m.name;
    }
  }
}

// constant() is eval()'s value to the bit in every direction where the material has no Phong lobe
// (the per-light estimator then evaluates it once per point), and absent where it has one; a
// caller's Bsdf that does not say so is taken to vary.
TEST(PhongBsdf, ConstantIsEvalWithoutALobe) {
  for (const dl::Material& m : kMaterials) {
    const dl::PhongBsdf f(m);
    const std::optional<vec3> c = f.constant();
    ASSERT_EQ(c.has_value(), m.specular == vec3(0.0f)) << m.name;
    if (!c) continue;
    dl::Rng rng(13, 4);
    for (int k = 0; k < 1000; ++k) {
      const float z = 1 - 2 * rng.uniform(), phi = 2 * float(kPi) * rng.uniform();
      const float r = std::sqrt(std::max(0.0f, 1 - z * z));
      const vec3 wi(r * std::cos(phi), r * std::sin(phi), z);
      ASSERT_EQ(f.eval(kNormal, wi, kWo), *c) << m.name << ", direction " << k;
    }
  }
  EXPECT_FALSE(Constant().constant().has_value());
}

TEST(Bsdf, DefaultSamplingIsTheCosineHemisphere) {
  const Constant f;
  EXPECT_FALSE(f.bound());
  dl::Rng rng(14, 4);
  double sum = 0;
  constexpr int kSamples = 100000;
  for (int k = 0; k < kSamples; ++k) {
    const dl::BsdfSample s = f.sample(kNormal, kWo, rng.uniform2());
    const float cos_theta = glm::dot(kNormal, s.wi);
    ASSERT_GE(cos_theta, -1e-6f);
    ASSERT_NEAR(s.pdf, std::max(0.0f, cos_theta) / float(kPi), 1e-5f);
    ASSERT_NEAR(f.pdf(kNormal, s.wi, kWo), s.pdf, 1e-6f);
    ASSERT_EQ(s.f, vec3(0.25f));
    if (s.pdf > 0) sum += 0.25 * double(cos_theta / s.pdf);  // f cos / p: exactly 0.25 pi each
  }
  EXPECT_NEAR(sum / kSamples, 0.25 * kPi, 1e-4);
}

// SurfaceHit::luminaire: the index into lights() of the emissive triangle or sphere hit, -1 for
// a surface that does not emit; degenerate emissive triangles (no luminaire) keep the count right.
TEST(SurfaceHit, NamesTheLuminaireHit) {
  dl::SceneDescription d;
  d.camera.resolution = {4, 4};
  dl::TriangleMesh floor;
  floor.positions = {{-5, 0, -5}, {5, 0, -5}, {5, 0, 5}, {-5, 0, 5}};
  floor.indices = {{0, 2, 1}, {0, 3, 2}};
  d.meshes.push_back(floor);
  dl::TriangleMesh lamp;  // a degenerate triangle between two real ones
  lamp.positions = {{-1, 2, -1}, {1, 2, -1}, {1, 2, 1}, {-1, 2, 1}, {3, 2, 0}};
  lamp.indices = {{0, 1, 2}, {4, 4, 1}, {0, 2, 3}};
  lamp.emission.radiance = vec3(1.0f);
  lamp.emission.two_sided = true;
  d.meshes.push_back(lamp);
  dl::Sphere ball;
  ball.center = {3, 1, 3};
  ball.radius = 0.5f;
  ball.emission.radiance = vec3(2.0f);
  d.spheres.push_back(ball);
  const dl::Scene scene(d);
  ASSERT_EQ(scene.lights().size(), 3u);
  auto luminaire = [&](const vec3& from, const vec3& to) {
    const auto hit = scene.intersect(dl::Ray{from, glm::normalize(to - from)});
    EXPECT_TRUE(hit);
    return hit ? hit->luminaire : -2;
  };
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[i]);
    EXPECT_EQ(luminaire({0, 0.5f, 0}, t.p0 + (t.e1 + t.e2) / 3.0f), int(i));
  }
  EXPECT_EQ(luminaire({0, 0.5f, 0}, ball.center), 2);
  EXPECT_EQ(luminaire({0, 1, 0}, {4, 0, -4}), -1);  // the floor
}

}  // namespace
