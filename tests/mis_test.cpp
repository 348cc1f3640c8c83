// Multiple importance sampling (EstimatorOptions::mis): every estimator with MIS is unbiased
// against the per-light estimate without it, on a Lambertian and a glossy scene, with triangles,
// a sphere and a finite sun, with each density; it is quieter than light sampling alone on a
// glossy floor under a large luminaire; and a caller's own Bsdf works with and without it.
#include <directlight/bsdf.h>
#include <directlight/direct_lighting.h>
#include <directlight/rng.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include <gtest/gtest.h>

#include "test_support.h"

#include <cmath>
#include <string>
#include <vector>

namespace {

using dl::AlphaStrategy;
using dl::EstimatorMode;
using glm::vec3;

float luminance(const vec3& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

// A floor of `floor` under a large one-sided lamp facing down, a small emissive ball, an
// occluder casting a shadow, and a 25-degree sun that enters where nothing covers the floor.
dl::SceneDescription glossy_room(const dl::Material& floor) {
  dl::SceneDescription d;
  d.camera.resolution = {4, 4};
  d.materials = {floor, {"grey", vec3(0.5f), vec3(0.0f), 0.0f}};
  d.meshes.push_back(dltest::quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, 0));             // faces +y
  dl::TriangleMesh lamp = dltest::quad({-1, 1.5f, -1}, {2, 0, 0}, {0, 0, 2}, 1);      // faces -y
  lamp.emission.radiance = vec3(3.0f, 2.5f, 2.0f);
  d.meshes.push_back(lamp);
  d.meshes.push_back(dltest::quad({0.8f, 0.6f, -0.4f}, {0, 0, 0.8f}, {0.6f, 0, 0}, 1));  // occluder
  dl::Sphere ball;
  ball.center = {-1.4f, 0.5f, 1.2f};
  ball.radius = 0.25f;
  ball.emission.radiance = vec3(4.0f);
  d.spheres.push_back(ball);
  dl::Sun sun;
  sun.direction = glm::normalize(vec3(0.9f, 0.6f, 0.3f));
  sun.irradiance = vec3(2.0f);
  sun.angular_diameter = 25.0f;  // wide, so that its pdf and the lobes' are alike (MIS weights matter)
  d.sun = sun;
  return d;
}

// Floor points, each seen from its own direction.
struct FloorPoint {
  vec3 x, wo;
};
const FloorPoint kFloorPoints[] = {
    {{0.0f, 0.0f, 0.0f}, glm::normalize(vec3(0.3f, 1.0f, 0.0f))},
    {{0.5f, 0.0f, 0.5f}, glm::normalize(vec3(-0.6f, 0.7f, 0.2f))},
    {{1.1f, 0.0f, 0.0f}, glm::normalize(vec3(0.1f, 1.0f, 0.4f))},   // under the occluder
    {{-1.5f, 0.0f, 1.5f}, glm::normalize(vec3(0.8f, 0.5f, -0.6f))},  // beside the ball
    {{1.8f, 0.0f, -1.8f}, glm::normalize(vec3(-0.9f, 0.4f, 0.0f))}};  // grazing towards the sun

dl::EstimatorOptions options(EstimatorMode mode, AlphaStrategy alpha, bool mis, int k = 1) {
  dl::EstimatorOptions o;
  o.mode = mode;
  o.alpha = alpha;
  o.mis = mis;
  o.shadow_rays = k;
  return o;
}

dl::EstimatorOptions sun_rays(dl::EstimatorOptions o, int n) {
  o.sun_rays = n;
  return o;
}

struct Moments {
  double mean = 0, variance = 0;  // of luminance per estimate
  double se(int n) const { return std::sqrt(variance / n); }
};

Moments moments(const dl::DirectLighting& d, const dl::ShadingPoint& sp, int n, std::uint64_t seed) {
  double sum = 0, sum2 = 0;
  std::uint64_t rays = 0;
  for (int j = 0; j < n; ++j) {
    dl::Sampler rng(dl::Rng::for_sample(seed, 0, static_cast<std::uint64_t>(j)));
    const double v = luminance(d.estimate(sp, rng, rays));
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  return {mean, std::max(0.0, sum2 / n - mean * mean) * n / (n - 1.0)};
}

const dl::EstimatorOptions kWithMis[] = {
    options(EstimatorMode::PerLight, AlphaStrategy::Uniform, true),
    options(EstimatorMode::Union, AlphaStrategy::Tree, true),
    options(EstimatorMode::Union, AlphaStrategy::Estimate, true),
    options(EstimatorMode::Union, AlphaStrategy::Uniform, true, 2),
    options(EstimatorMode::SunPlusUnion, AlphaStrategy::Tree, true),
    options(EstimatorMode::SunPlusUnion, AlphaStrategy::Power, true, 3),
    sun_rays(options(EstimatorMode::SunPlusUnion, AlphaStrategy::Tree, true), 1)};

std::string label(const dl::EstimatorOptions& o) {
  return std::string(dl::to_string(o.mode)) + "/" + std::string(dl::to_string(o.alpha)) + "/k" +
         std::to_string(o.shadow_rays) + "/sun" + std::to_string(o.sun_rays);
}

// The glossy room with every density, and the Lambertian Cornell box of two luminaires.
TEST(Mis, EveryEstimatorIsUnbiasedAgainstPerLight) {
  const dl::Material glossy{"glossy", vec3(0.3f), vec3(0.5f), 60.0f};
  const dl::Material matte{"matte", vec3(0.7f), vec3(0.0f), 0.0f};
  struct Case {
    std::string name;
    dl::SceneDescription scene;
    dl::SamplingOptions densities;
  };
  std::vector<Case> cases;
  for (const dl::Material* m : {&glossy, &matte}) {
    cases.push_back({m->name + " room, area", glossy_room(*m), {}});
    cases.push_back({m->name + " room, spherical", glossy_room(*m),
                     {dl::TriangleSampling::Spherical, dl::SphereSampling::SolidAngle}});
  }
  cases.push_back({"glossy room, unit-triangle, visible", glossy_room(glossy),
                   {dl::TriangleSampling::UnitTriangle, dl::SphereSampling::Visible}});
  const int comparisons = static_cast<int>(cases.size() * std::size(kFloorPoints) * std::size(kWithMis));
  const double z = dltest::sidak_z(comparisons, 1e-3);
  constexpr int kSamples = 6000;
  std::uint64_t seed = 1;
  for (const Case& c : cases) {
    const dl::Scene scene(c.scene);
    dl::EstimatorOptions per_light = options(EstimatorMode::PerLight, AlphaStrategy::Uniform, false);
    per_light.densities = c.densities;
    const dl::DirectLighting reference(scene, per_light);
    for (const FloorPoint& p : kFloorPoints) {
      const dltest::PhongPoint sp(p.x, {0, 1, 0}, p.wo, c.scene.materials[0]);
      const Moments ref = moments(reference, sp, 4 * kSamples, seed++);
      ASSERT_GT(ref.mean, 0.0) << c.name;
      for (dl::EstimatorOptions o : kWithMis) {
        o.densities = c.densities;
        const dl::DirectLighting mis(scene, o);
        const Moments m = moments(mis, sp, kSamples, seed++);
        const double se = std::hypot(ref.se(4 * kSamples), m.se(kSamples));
        EXPECT_LE(std::abs(m.mean - ref.mean), z * se + 1e-6 * ref.mean)
            << c.name << ", " << label(o) << ", point (" << p.x.x << ", " << p.x.z << "): " << m.mean
            << " vs per-light " << ref.mean << " (se " << se << ")";
      }
    }
  }
}

// The paper's scenes (spheres and the sun through a window among them) at the camera's hits,
// shaded glossy so that MIS draws its BSDF samples.
TEST(Mis, PaperScenesAreUnbiased) {
  const dl::Material grey{"satin", vec3(0.4f), vec3(0.3f), 12.0f};
  const char* files[] = {"cornell2.json", "spheres.json", "sunroom.json"};
  const int points_per_scene = 6;
  const double z = dltest::sidak_z(int(std::size(files)) * points_per_scene * 3, 1e-3);
  constexpr int kSamples = 4000;
  std::uint64_t seed = 100;
  for (const char* file : files) {
    const dl::Scene scene(dltest::paper_scene(file, {6, 5}));
    const auto points = dltest::surface_points(scene, 3);
    const dl::DirectLighting reference(scene, options(EstimatorMode::PerLight, AlphaStrategy::Uniform, false));
    int tested = 0;
    for (std::size_t k = 0; k < points.size() && tested < points_per_scene; k += 5) {
      const dltest::PhongPoint sp(points[k].first, points[k].second, points[k].second, grey);
      const Moments ref = moments(reference, sp, 4 * kSamples, seed++);
      if (ref.mean <= 0) continue;
      ++tested;
      for (EstimatorMode mode : {EstimatorMode::PerLight, EstimatorMode::Union, EstimatorMode::SunPlusUnion}) {
        const dl::DirectLighting mis(scene, options(mode, AlphaStrategy::Tree, true));
        const Moments m = moments(mis, sp, kSamples, seed++);
        const double se = std::hypot(ref.se(4 * kSamples), m.se(kSamples));
        EXPECT_LE(std::abs(m.mean - ref.mean), z * se + 1e-6 * ref.mean)
            << file << ", " << dl::to_string(mode) << ", point " << k << ": " << m.mean << " vs "
            << ref.mean << " (se " << se << ")";
      }
    }
    EXPECT_EQ(tested, points_per_scene) << file;
  }
}

// A glossy floor (Phong exponent 200) whose highlight is the large lamp: light sampling finds the
// lamp but rarely the lobe; the BSDF's samples find the lobe. MIS must be quieter per estimate,
// for the union and per-light alike.
TEST(Mis, IsQuieterOnAGlossyFloorUnderALargeLuminaire) {
  const dl::Material shiny{"shiny", vec3(0.05f), vec3(0.8f), 200.0f};
  const dl::Scene scene(glossy_room(shiny));
  const dltest::PhongPoint sp({0.0f, 0.0f, 0.0f}, {0, 1, 0}, glm::normalize(vec3(0.3f, 1.0f, 0.1f)), shiny);
  for (EstimatorMode mode : {EstimatorMode::PerLight, EstimatorMode::Union}) {
    const Moments light = moments(dl::DirectLighting(scene, options(mode, AlphaStrategy::Tree, false)), sp, 20000, 7);
    const Moments mis = moments(dl::DirectLighting(scene, options(mode, AlphaStrategy::Tree, true)), sp, 20000, 8);
    EXPECT_LT(mis.variance, 0.5 * light.variance)
        << dl::to_string(mode) << ": variance with MIS " << mis.variance << ", light sampling alone "
        << light.variance;
    EXPECT_NEAR(mis.mean, light.mean, 5 * std::hypot(mis.se(20000), light.se(20000))) << dl::to_string(mode);
  }
}

// A caller's Bsdf: a constant albedo that implements eval() alone. Without MIS it gives exactly
// the estimates of PhongBsdf of that albedo (the same numbers, the same f); with MIS (the default
// cosine sampling) the same mean.
class Matte final : public dl::Bsdf {
 public:
  explicit Matte(vec3 albedo) : f_(albedo * (1.0f / 3.14159265358979f)) {}
  vec3 eval(const vec3&, const vec3&, const vec3&) const override { return f_; }

 private:
  vec3 f_;
};

TEST(Mis, CallerBsdfMatchesThePhongOfItsAlbedo) {
  const dl::Material matte{"matte", vec3(0.6f), vec3(0.0f), 0.0f};
  const dl::Scene scene(glossy_room(matte));
  const Matte own(matte.albedo);
  const double z = dltest::sidak_z(int(std::size(kFloorPoints)), 1e-3);
  for (const FloorPoint& p : kFloorPoints) {
    const dltest::PhongPoint phong(p.x, {0, 1, 0}, p.wo, matte);
    dl::ShadingPoint mine = phong;
    mine.bsdf = &own;
    const dl::DirectLighting plain(scene, options(EstimatorMode::Union, AlphaStrategy::Tree, false));
    std::uint64_t rays = 0;
    for (int j = 0; j < 200; ++j) {
      dl::Sampler a(dl::Rng::for_sample(5, 0, j)), b(dl::Rng::for_sample(5, 0, j));
      const vec3 u = plain.estimate(phong, a, rays), v = plain.estimate(mine, b, rays);
      ASSERT_NEAR(u.x, v.x, 1e-6f * std::max(1.0f, u.x));
    }
    const dl::DirectLighting mis(scene, options(EstimatorMode::Union, AlphaStrategy::Tree, true));
    const Moments a = moments(plain, phong, 8000, 21), b = moments(mis, mine, 8000, 22);
    EXPECT_LE(std::abs(a.mean - b.mean), z * std::hypot(a.se(8000), b.se(8000)))
        << "point (" << p.x.x << ", " << p.x.z << ")";
  }
}

// What MIS weighs a BSDF sample with, LightSet::pdf(wi), is the pdf its light sample returned:
// for every luminaire of the glossy room and every density, all but a few in 10^4 of the samples
// that carry light agree to 1e-3 (the rest: float directions that graze a sphere's silhouette
// and miss it, where a sample carries almost nothing).
TEST(Mis, LuminairePdfAgreesWithItsSamples) {
  const dl::Material matte{"matte", vec3(0.6f), vec3(0.0f), 0.0f};
  for (dl::TriangleSampling t : {dl::TriangleSampling::Area, dl::TriangleSampling::UnitTriangle,
                                 dl::TriangleSampling::Spherical})
    for (dl::SphereSampling sph : {dl::SphereSampling::Area, dl::SphereSampling::Visible,
                                   dl::SphereSampling::SolidAngle}) {
      const dl::Scene scene(glossy_room(matte));
      const dl::LightSet lights = scene.lights().with_densities({t, sph});
      for (const FloorPoint& p : kFloorPoints)
        for (std::size_t i = 0; i < lights.size(); ++i) {
          dl::Rng rng(31, i);
          int carrying = 0, differ = 0;
          for (int k = 0; k < 4000; ++k) {
            const dl::LightSample s = lights.sample(i, p.x, {0, 1, 0}, rng.uniform2());
            if (!(s.pdf > 0) || s.Le == vec3(0.0f) || s.is_delta || s.wi.y <= 0) continue;
            ++carrying;
            differ += !(std::abs(lights.pdf(i, p.x, {0, 1, 0}, s.wi) - s.pdf) <= 1e-3f * s.pdf);
          }
          EXPECT_LE(differ, 2 + carrying / 2000)
              << dl::to_string(t) << "/" << dl::to_string(sph) << ", luminaire " << i << ": "
              << differ << " of " << carrying;
        }
    }
}

// A Lambertian point is light-sampled alone with MIS on: the same estimate from the same numbers,
// and no BSDF ray.
TEST(Mis, LambertianPointsAreLightSampledAlone) {
  const dl::Material matte{"matte", vec3(0.6f), vec3(0.0f), 0.0f};
  const dl::Scene scene(glossy_room(matte));
  for (EstimatorMode mode : {EstimatorMode::PerLight, EstimatorMode::Union, EstimatorMode::SunPlusUnion}) {
    const dl::DirectLighting plain(scene, options(mode, AlphaStrategy::Tree, false));
    const dl::DirectLighting mis(scene, options(mode, AlphaStrategy::Tree, true));
    for (const FloorPoint& p : kFloorPoints) {
      const dltest::PhongPoint sp(p.x, {0, 1, 0}, p.wo, matte);
      for (int j = 0; j < 50; ++j) {
        dl::Sampler a(dl::Rng::for_sample(9, 0, j)), b(dl::Rng::for_sample(9, 0, j));
        std::uint64_t ra = 0, rb = 0;
        ASSERT_EQ(plain.estimate(sp, a, ra), mis.estimate(sp, b, rb)) << dl::to_string(mode);
        ASSERT_EQ(ra, rb) << dl::to_string(mode);
      }
    }
  }
}

// MIS leaves the numbers of the light samples where they were and asks for more after them.
TEST(Mis, DrawsTheBsdfDimensionsAfterTheLightSamples) {
  const dl::Material glossy{"glossy", vec3(0.3f), vec3(0.5f), 60.0f};
  const dl::Scene scene(glossy_room(glossy));
  const dltest::PhongPoint sp(kFloorPoints[0].x, {0, 1, 0}, kFloorPoints[0].wo, glossy);
  for (int k : {1, 2}) {
    const dl::DirectLighting plain(scene, options(EstimatorMode::SunPlusUnion, AlphaStrategy::Tree, false, k));
    const dl::DirectLighting mis(scene, options(EstimatorMode::SunPlusUnion, AlphaStrategy::Tree, true, k));
    dl::Sampler a(dl::SamplerType::Sobol, 3), b(dl::SamplerType::Sobol, 3);
    a.start_pixel_sample(9, 0);
    b.start_pixel_sample(9, 0);
    std::uint64_t rays = 0;
    plain.estimate(sp, a, rays);
    mis.estimate(sp, b, rays);
    for (int j = 0; j < k; ++j) a.get2d();  // the K BSDF directions
    EXPECT_EQ(a.get1d(), b.get1d()) << "k = " << k;
  }
}

}  // namespace
