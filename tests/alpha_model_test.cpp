// Tests of the `fitted` alpha strategy and the data it is fitted to (docs/alpha_fitting.md):
//   1. fitted_alphas on random feature tables and parameters, extreme ones included: a
//      distribution over the contributing luminaires that keeps every one of them at or above
//      floor / N_c (the false-zero rule for every parameter value), the family's closed form, and
//      its invariance to the features' units;
//   2. DirectLighting::features against closed forms on a hand-made scene, and the default model
//      against the `estimate` strategy on every scene of scenes/;
//   3. load_alpha_model: a valid params.json, and every way one can be wrong;
//   4. the .dlref file: a bit-exact round trip, and the reader's refusal of every defect that
//      docs/alpha_fitting.md lists, made by editing the bytes of a written file;
//   5. gather_reference: deterministic at any thread count, well-formed records, and moments that
//      agree (within Sidak-corrected confidence bounds) with another sample count and with the
//      per-light render of the same scene.
// Fixed seeds throughout: a correct implementation passes deterministically.

#include <directlight/alpha_model.h>
#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/reference_data.h>
#include <directlight/reference_gathering.h>
#include <directlight/rng.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include "test_support.h"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace fs = std::filesystem;
using dltest::paper_scene;
using dltest::scene_file;
using dltest::surface_points;
using dl::AlphaStrategy;
using dl::EstimatorMode;
using dl::LuminaireFeatures;
using glm::dvec3;
using glm::vec3;

constexpr double kPi = std::numbers::pi;

double luminance(const vec3& c) {
  return 0.2126 * double(c.x) + 0.7152 * double(c.y) + 0.0722 * double(c.z);
}

fs::path temp_dir(const std::string& name) { return dltest::temp_dir("alpha_model_test", name); }

// --- The significance of this file's statistical comparisons --------------------------------

// An upper bound on the comparisons of pairs of estimates below; each test counts its own.
constexpr int kShareSampleCounts = 3;
constexpr int kShareAgainstRender = 1;
constexpr int kComparisons = kShareSampleCounts + kShareAgainstRender;
constexpr double kFamilySignificance = 1e-3;

// The two-sided normal quantile for the Sidak-corrected per-comparison significance.
double z_bound() {
  static const double z = dltest::sidak_z(kComparisons, kFamilySignificance);
  return z;
}

// DL_ALPHA_MODEL_TEST_SEED=n shifts the seeds of the statistical tests, to check their margins.
std::uint64_t seed_offset() {
  const char* s = std::getenv("DL_ALPHA_MODEL_TEST_SEED");
  return s ? std::stoull(s) * 1000003ull : 0;
}

class Agreement {
 public:
  explicit Agreement(int share) : share_(share) {}
  ~Agreement() { EXPECT_LE(made_, share_) << "more comparisons than this test's share"; }

  void check(const std::string& what, double a, double va, double b, double vb) {
    ++made_;
    const double sigma = std::sqrt(va + vb);
    ASSERT_GT(sigma, 0.0) << what;
    std::printf("  %s: %.6g vs %.6g, %.2f sigma (bound %.2f)\n", what.c_str(), a, b,
                std::abs(a - b) / sigma, z_bound());
    EXPECT_LE(std::abs(a - b), z_bound() * sigma)
        << what << ": " << a << " (variance " << va << ") vs " << b << " (variance " << vb << ")";
  }

 private:
  int share_;
  int made_ = 0;
};

// --- 1. fitted_alphas ------------------------------------------------------------------------

using Theta = std::array<double, dl::kParameterCount>;

std::vector<double> fitted(std::span<const LuminaireFeatures> f, const Theta& theta) {
  std::vector<double> alpha(f.size(), -7.0);  // every entry must be written
  dl::fitted_alphas<double>(f, theta.data(), alpha);
  return alpha;
}

// The family written out from docs/alpha_fitting.md with pow() and products instead of logs and
// a shifted softmax: for parameters small enough that nothing overflows.
std::vector<double> closed_form(std::span<const LuminaireFeatures> f, const Theta& theta) {
  std::array<double, dl::kFeatureCount> mean{};
  for (int k = 0; k < dl::kFeatureCount; ++k) {
    double sum = 0;
    int n = 0;
    for (const LuminaireFeatures& l : f)
      if (l.contributes && l.value[k] != dl::kUndefined) sum += double(l.value[k]), ++n;
    mean[k] = n > 0 ? sum / n : 0.0;
  }
  std::vector<double> w(f.size(), 0.0);
  double total = 0;
  int contributing = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (!f[i].contributes) continue;
    ++contributing;
    double wi = f[i].is_sun ? std::exp(theta[dl::kParameterSun]) : 1.0;
    for (int k = 0; k < dl::kFeatureCount; ++k)
      if (f[i].value[k] != dl::kUndefined && mean[k] > 0)
        wi *= std::pow(std::max(double(f[i].value[k]) / mean[k], dl::kFeatureClamp), theta[k]);
    w[i] = wi;
    total += wi;
  }
  const double floor = theta[dl::kParameterFloor];
  for (std::size_t i = 0; i < f.size(); ++i)
    if (f[i].contributes) w[i] = (1 - floor) * w[i] / total + floor / contributing;
  return w;
}

// Random feature tables: luminaires that do not contribute, undefined features, zeros, huge and
// tiny (subnormal) values, at most one sun, whose distance, cosine at the luminaire and solid
// angle are undefined as DirectLighting makes them.
class Tables {
 public:
  explicit Tables(std::uint64_t seed) : g_(seed) {}

  std::vector<LuminaireFeatures> table(bool extreme_values = true) {
    const int n = pick(0, 12);
    std::vector<LuminaireFeatures> f(n);
    const bool sun = n > 0 && chance(0.3);
    for (int i = 0; i < n; ++i) {
      LuminaireFeatures& l = f[i];
      l.contributes = chance(0.75);
      l.is_sun = sun && i == n - 1;
      for (int k = 0; k < dl::kFeatureCount; ++k) l.value[k] = value(extreme_values);
      if (l.is_sun)
        l.value[dl::kFeatureDistance] = l.value[dl::kFeatureCosLuminaire] =
            l.value[dl::kFeatureSolidAngle] = dl::kUndefined;
    }
    return f;
  }

  Theta theta(bool extreme = true) {
    Theta t{};
    for (std::size_t k = 0; k < dl::kParameterSun + 1; ++k) {
      const double r = uniform(0, 1);
      if (!extreme)
        t[k] = uniform(-2, 2);
      else if (r < 0.15)
        t[k] = 0;
      else if (r < 0.3)
        t[k] = 50;
      else if (r < 0.45)
        t[k] = -50;
      else
        t[k] = uniform(-50, 50);
    }
    const double r = uniform(0, 1);
    t[dl::kParameterFloor] = r < 0.2   ? dl::kMinFloor
                             : r < 0.3 ? 1.0
                                       : std::exp(uniform(std::log(dl::kMinFloor), 0.0));
    return t;
  }

  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(g_); }
  int pick(int a, int b) { return std::uniform_int_distribution<int>(a, b)(g_); }
  bool chance(double p) { return uniform(0, 1) < p; }

 private:
  float value(bool extreme) {
    const double r = uniform(0, 1);
    if (r < 0.1) return dl::kUndefined;
    if (r < 0.25) return 0.0f;
    if (extreme && r < 0.32)
      return static_cast<float>(std::exp(uniform(std::log(1e30), std::log(3e38))));
    if (extreme && r < 0.39)
      return static_cast<float>(std::exp(uniform(std::log(1e-44), std::log(1e-30))));
    return static_cast<float>(std::exp(uniform(std::log(1e-6), std::log(1e6))));
  }

  std::mt19937_64 g_;
};

int count_contributing(std::span<const LuminaireFeatures> f) {
  return static_cast<int>(std::count_if(f.begin(), f.end(), [](auto& l) { return l.contributes; }));
}

TEST(FittedAlphas, ADistributionOverTheContributingLuminairesWithTheFloorForAnyParameters) {
  Tables random(1);
  int none = 0, extreme = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const std::vector<LuminaireFeatures> f = random.table();
    const Theta theta = random.theta();
    const std::vector<double> alpha = fitted(f, theta);
    const int nc = count_contributing(f);
    const double share = theta[dl::kParameterFloor] / nc;
    double sum = 0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      ASSERT_TRUE(std::isfinite(alpha[i])) << "trial " << trial << ", luminaire " << i;
      if (!f[i].contributes) {
        ASSERT_EQ(alpha[i], 0.0) << "trial " << trial << ", luminaire " << i;
        continue;
      }
      // Exactly: (1 - floor) w / total >= 0 and rounding a sum is monotone.
      ASSERT_GE(alpha[i], share) << "trial " << trial << ", luminaire " << i << " of " << nc;
      ASSERT_LE(alpha[i], 1.0 + 1e-12) << "trial " << trial;
      sum += alpha[i];
      extreme += alpha[i] == share && theta[dl::kParameterFloor] < 1;  // softmax gave it 0
    }
    if (nc == 0) {
      ++none;
    } else {
      ASSERT_NEAR(sum, 1.0, 1e-12) << "trial " << trial;
    }
  }
  EXPECT_GT(none, 100);      // tables where nothing contributes: all 0
  EXPECT_GT(extreme, 1000);  // luminaires left with the floor alone: the rule is what holds them
}

TEST(FittedAlphas, ZeroParametersAreUniformForAnyFloor) {
  Tables random(2);
  for (int trial = 0; trial < 2000; ++trial) {
    const std::vector<LuminaireFeatures> f = random.table();
    Theta theta{};
    theta[dl::kParameterFloor] = random.theta()[dl::kParameterFloor];
    const std::vector<double> alpha = fitted(f, theta);
    const int nc = count_contributing(f);
    for (std::size_t i = 0; i < f.size(); ++i)
      ASSERT_NEAR(alpha[i], f[i].contributes ? 1.0 / nc : 0.0, 1e-15) << "trial " << trial;
  }
}

TEST(FittedAlphas, MatchTheFamilysClosedForm) {
  Tables random(3);
  for (int trial = 0; trial < 5000; ++trial) {
    const std::vector<LuminaireFeatures> f = random.table(false);
    const Theta theta = random.theta(false);
    const std::vector<double> a = fitted(f, theta), b = closed_form(f, theta);
    // The features are floats: the library may take their logs in float too, which is good to
    // some 1e-7 per log, times |theta| <= 2 and a log of up to 14 in each of six features.
    for (std::size_t i = 0; i < f.size(); ++i)
      ASSERT_NEAR(a[i], b[i], 1e-4 * b[i]) << "trial " << trial << ", luminaire " << i;
  }
  // The special cases the header names, on one table: theta_power = 1 is proportional to power.
  std::vector<LuminaireFeatures> f(3);
  const float power[3] = {1.0f, 3.0f, 6.0f};
  for (int i = 0; i < 3; ++i) {
    f[i].contributes = true;
    f[i].value.fill(0.5f);
    f[i].value[dl::kFeaturePower] = power[i];
  }
  Theta theta{};
  theta[dl::kFeaturePower] = 1;
  theta[dl::kParameterFloor] = 0.1;
  const std::vector<double> a = fitted(f, theta);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], 0.9 * double(power[i]) / 10.0 + 0.1 / 3, 1e-6);
  // theta_sun = log 4 makes the sun 4 times as likely as a luminaire with the same features.
  f[2].value = f[1].value;
  f[2].is_sun = true;
  theta[dl::kParameterSun] = std::log(4.0);
  theta[dl::kParameterFloor] = dl::kMinFloor;
  const std::vector<double> s = fitted(f, theta);
  EXPECT_NEAR((s[2] - dl::kMinFloor / 3) / (s[1] - dl::kMinFloor / 3), 4.0, 1e-9);
}

TEST(FittedAlphas, ScalingAFeatureAcrossLuminairesChangesNothing) {
  Tables random(4);
  for (int trial = 0; trial < 5000; ++trial) {
    const std::vector<LuminaireFeatures> f = random.table(false);
    const Theta theta = random.theta();
    const std::vector<double> alpha = fitted(f, theta);
    const int k = random.pick(0, dl::kFeatureCount - 1);
    // A power of two scales exactly: the alphas are the same to the last bit. Any other factor
    // changes the float features' rounding, hence the tolerance (and moderate parameters).
    for (const auto& [scale, exact] : {std::pair{0x1p-20f, true}, std::pair{0x1p+17f, true},
                                       std::pair{3.7f, false}, std::pair{1e-3f, false}}) {
      Theta t = theta;
      if (!exact)
        for (std::size_t j = 0; j < dl::kParameterSun; ++j) t[j] = std::clamp(t[j], -2.0, 2.0);
      const std::vector<double> base = exact ? alpha : fitted(f, t);
      std::vector<LuminaireFeatures> g = f;
      for (LuminaireFeatures& l : g)
        if (l.value[k] != dl::kUndefined) l.value[k] *= scale;
      const std::vector<double> scaled = fitted(g, t);
      for (std::size_t i = 0; i < f.size(); ++i) {
        if (exact) {
          ASSERT_EQ(scaled[i], base[i]) << "trial " << trial << ", feature " << k << " x " << scale;
        } else {
          ASSERT_NEAR(scaled[i], base[i], 1e-5 * base[i])
              << "trial " << trial << ", feature " << k << " x " << scale;
        }
      }
    }
  }
}

// --- 2. Features, and the default model on the scenes ---------------------------------------

dltest::PhongPoint shading_point(const vec3& x, const vec3& n, const vec3& eye,
                                 const dl::Material& m) {
  return {x, glm::normalize(n), glm::normalize(eye - x), m};
}

std::vector<std::string> all_scene_files() {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(fs::path(DL_SOURCE_DIR) / "scenes"))
    if (e.path().extension() == ".json") files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  return files;
}

dl::EstimatorOptions options(EstimatorMode mode, AlphaStrategy alpha) {
  dl::EstimatorOptions o;
  o.mode = mode;
  o.alpha = alpha;
  return o;
}

// AlphaModel{} is `estimate` with its default floor 0.1: the same alphas (up to the clamp at
// 1e-6 of the mean and float against double) from the same random numbers, on every scene.
TEST(FittedAlphasOnTheScenes, TheDefaultModelIsTheEstimateStrategy) {
  const dl::Material white{"white", vec3(0.73f), vec3(0.2f), 20.0f};
  const std::vector<std::string> files = all_scene_files();
  ASSERT_GE(files.size(), 6u);
  int sun_points = 0;
  for (const std::string& file : files) {
    const dl::Scene scene(paper_scene(file, {16, 12}));
    const dl::LightSet& lights = scene.lights();
    const auto points = surface_points(scene, 1);
    ASSERT_GT(points.size(), 100u) << file;
    std::vector<float> a(lights.size()), b(lights.size());
    std::vector<LuminaireFeatures> f(lights.size());
    for (EstimatorMode mode : {EstimatorMode::Union, EstimatorMode::SunPlusUnion}) {
      const dl::DirectLighting fit(scene, options(mode, AlphaStrategy::Fitted));
      const dl::DirectLighting est(scene, options(mode, AlphaStrategy::Estimate));
      ASSERT_EQ(fit.options().model.theta, dl::AlphaModel{}.theta);
      const std::string what = file + ", " + std::string(dl::to_string(mode));
      double worst = 0;
      for (std::size_t k = 0; k < points.size(); ++k) {
        const auto& [x, n] = points[k];
        const auto sp = shading_point(x, n, x + n, white);
        dl::Rng r1(7, k), r2(7, k), r3(7, k);
        fit.alphas(sp, a);
        est.alphas(sp, b);
        fit.features(sp, f);
        // The same random numbers consumed: what follows in `estimate` is the same too.
        const std::uint32_t n1 = r1.next_u32(), n2 = r2.next_u32(), n3 = r3.next_u32();
        ASSERT_EQ(n1, n2) << what;
        ASSERT_EQ(n3, n2) << what;
        for (std::size_t i = 0; i < lights.size(); ++i) {
          worst = std::max(worst, double(std::abs(a[i] - b[i])));
          ASSERT_NEAR(a[i], b[i], 1e-5) << what << ", point " << k << ", luminaire " << i;
          const bool sun = std::holds_alternative<dl::SunLuminaire>(lights[i]);
          const bool can =
              lights.can_contribute(i, x, n) && !(sun && mode == EstimatorMode::SunPlusUnion);
          ASSERT_EQ(f[i].contributes, can) << what << ", luminaire " << i;
          ASSERT_EQ(f[i].is_sun, sun) << what;
          ASSERT_EQ(a[i] > 0, can) << what << ", luminaire " << i;
          if (sun && mode == EstimatorMode::SunPlusUnion) {
            ASSERT_EQ(a[i], 0.0f) << what;
            ++sun_points;
          }
        }
      }
      std::printf("  %-40s largest |fitted - estimate| %.2g\n", what.c_str(), worst);
    }
  }
  EXPECT_GT(sun_points, 100);  // sunroom's sun, left out of the union in sun+union
}

// The renderer's alphas are fitted_alphas of the features (what dlfit fits), also when it computes
// only the features whose exponent is nonzero (some exponents 0 below, as dlfit --hold leaves
// them), and it draws the same random numbers whatever the parameters.
TEST(FittedAlphasOnTheScenes, TheRenderersAlphasAreTheFamilyOfTheFeatures) {
  const dl::Material white{"white", vec3(0.73f), vec3(0.2f), 20.0f};
  const Theta models[] = {{0.6, 0.4, -1.5, 0.8, 1.2, 0.5, 2.0, 0.02},
                          {3, -2, 4, 2, -3, 2, -5, dl::kMinFloor},
                          {0, 1, 0, 0, 0, 0, 0, 0.1},
                          {0, 0, -2, 1, 0, 0, 1.5, 0.05},
                          {0, 0, 0, 0, 0, 0.7, 0, 0.2},
                          {0, 0, 0, 0, 0, 0, 0, 1}};
  for (const char* file : {"cornell32.json", "sunroom.json", "spheres.json", "figure10.json"}) {
    const dl::Scene scene(paper_scene(file, {12, 9}));
    const std::size_t n_lights = scene.lights().size();
    const auto points = surface_points(scene, 2);
    std::vector<float> alpha(n_lights);
    std::vector<double> expected(n_lights);
    std::vector<LuminaireFeatures> f(n_lights);
    for (EstimatorMode mode : {EstimatorMode::Union, EstimatorMode::SunPlusUnion})
      for (const Theta& theta : models) {
        dl::EstimatorOptions o = options(mode, AlphaStrategy::Fitted);
        o.model.theta = theta;
        const dl::DirectLighting direct(scene, o);
        for (std::size_t k = 0; k < points.size(); ++k) {
          const auto& [x, n] = points[k];
          const auto sp = shading_point(x, n, x + n, white);
          dl::Rng r1(11, k), r2(11, k);
          direct.alphas(sp, alpha);
          direct.features(sp, f);
          ASSERT_EQ(r1.next_u32(), r2.next_u32()) << file;
          dl::fitted_alphas<double>(f, theta.data(), expected);
          for (std::size_t i = 0; i < n_lights; ++i)
            ASSERT_NEAR(alpha[i], expected[i], 1e-6 * expected[i] + 1e-12)
                << file << ", " << dl::to_string(mode) << ", point " << k << ", luminaire " << i
                << ", theta[0] " << theta[0];
        }
      }
  }
}

// Van Oosterom & Strackee (1983) with the vertex vectors unnormalized, in double.
double triangle_solid_angle(const dvec3& x, const dvec3& p0, const dvec3& p1, const dvec3& p2) {
  const dvec3 a = p0 - x, b = p1 - x, c = p2 - x;
  const double la = glm::length(a), lb = glm::length(b), lc = glm::length(c);
  const double num = std::abs(glm::dot(a, glm::cross(b, c)));
  const double den = la * lb * lc + glm::dot(a, b) * lc + glm::dot(a, c) * lb + glm::dot(b, c) * la;
  return 2.0 * std::atan2(num, den);
}

dl::TriangleMesh triangle(const vec3& a, const vec3& b, const vec3& c, const vec3& radiance,
                          bool two_sided = false) {
  dl::TriangleMesh m;
  m.positions = {a, b, c};
  m.indices = {{0, 1, 2}};
  m.emission.radiance = radiance;
  m.emission.two_sided = two_sided;
  return m;
}

// Above a floor: a one-sided triangle facing down, a two-sided tilted triangle, a one-sided
// triangle facing up (it cannot contribute below it), a sphere and a sun.
struct HandMade {
  dl::SceneDescription description;
  dl::Scene scene;
  dl::Material grey{"grey", vec3(0.5f), vec3(0.3f), 8.0f};

  static dl::SceneDescription make() {
    dl::SceneDescription d;
    // (b - a) x (c - a) = (0, -0.48, 0.08): facing down, towards the floor.
    d.meshes.push_back(triangle({-0.3f, 1.2f, -0.2f}, {0.5f, 1.2f, -0.2f}, {0.1f, 1.3f, 0.4f},
                                {4.0f, 3.0f, 2.0f}));
    // Two-sided, its front towards +x (normal along (0.5, -0.19, 0.14)).
    d.meshes.push_back(triangle({-0.6f, 0.5f, -0.4f}, {-0.4f, 1.1f, -0.3f}, {-0.7f, 0.9f, 0.5f},
                                {1.0f, 2.0f, 3.0f}, true));
    // Facing up, above the floor: its back is towards every floor point.
    d.meshes.push_back(
        triangle({0.8f, 0.9f, 0.8f}, {0.8f, 0.9f, 1.2f}, {1.3f, 0.9f, 0.8f}, {5.0f, 5.0f, 5.0f}));
    dl::Sphere ball;
    ball.center = {1.0f, 0.8f, 0.3f};
    ball.radius = 0.25f;
    ball.emission.radiance = {2.0f, 2.5f, 3.0f};
    d.spheres.push_back(ball);
    dl::Sun sun;
    sun.direction = glm::normalize(vec3(0.3f, 1.0f, 0.2f));
    sun.irradiance = {800.0f, 700.0f, 600.0f};
    d.sun = sun;
    d.camera.position = {0, 2, 3};
    d.camera.look_at = {0, 0, 0};
    d.camera.resolution = {8, 8};
    return d;
  }

  HandMade() : description(make()), scene(description) {}
};

TEST(AlphaFeatures, MatchClosedFormsOnAHandMadeScene) {
  const HandMade h;
  const dl::LightSet& lights = h.scene.lights();
  ASSERT_EQ(lights.size(), 5u);  // three triangles, the sphere, the sun
  const auto& down = std::get<dl::TriangleLuminaire>(lights[0]);
  const auto& tilted = std::get<dl::TriangleLuminaire>(lights[1]);
  ASSERT_TRUE(std::holds_alternative<dl::TriangleLuminaire>(lights[2]));
  const auto& ball = std::get<dl::SphereLuminaire>(lights[3]);
  const auto& sun = std::get<dl::SunLuminaire>(lights[4]);
  ASSERT_LT(down.normal.y, -0.95f);

  const dl::DirectLighting direct(h.scene, options(EstimatorMode::Union, AlphaStrategy::Fitted));
  // The sun's power: its irradiance over the scene's bounding disc.
  const double sun_power = luminance(sun.irradiance) * kPi * double(h.scene.bounding_radius()) *
                           double(h.scene.bounding_radius());
  EXPECT_NEAR(luminance(lights.power(4)), sun_power, 1e-5 * sun_power);
  auto near = [](double a, double b) { return std::abs(a - b) <= 2e-5 * std::abs(b) + 1e-6; };

  int checked = 0, front = 0, back = 0;  // the two-sided triangle seen from its front, back
  // Floor points on either side of the two-sided triangle's plane, one with a tilted normal, and
  // one facing -x, which puts the sun and the sphere below its horizon.
  for (const auto& [x, n] : std::vector<std::pair<vec3, vec3>>{
           {{0.1f, 0.0f, 0.05f}, {0, 1, 0}},
           {{-0.9f, 0.0f, 0.2f}, {0, 1, 0}},
           {{-1.5f, 0.0f, 0.0f}, {0, 1, 0}},
           {{0.6f, 0.0f, -0.5f}, glm::normalize(vec3(0.2f, 1.0f, -0.3f))},
           {{0.2f, 0.3f, 0.1f}, glm::normalize(vec3(-1.0f, -0.1f, -0.2f))}}) {
    const auto sp = shading_point(x, n, {0, 2, 3}, h.grey);
    std::vector<LuminaireFeatures> f(lights.size());
    direct.features(sp, f);
    const std::string at = "at (" + std::to_string(x.x) + ", " + std::to_string(x.y) + ", " +
                           std::to_string(x.z) + ")";
    const dvec3 xd(sp.point), nd(sp.normal);
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const LuminaireFeatures& l = f[i];
      const std::string what = at + ", luminaire " + std::to_string(i);
      EXPECT_EQ(l.is_sun, i == 4) << what;
      ASSERT_EQ(l.contributes, lights.can_contribute(i, sp.point, sp.normal)) << what;
      if (!l.contributes) {
        for (float v : l.value) EXPECT_EQ(v, 0.0f) << what;
        continue;
      }
      ++checked;
      // The estimate: Eq. 3 without visibility at the luminaire's hashed point (estimate_u).
      const dl::LightSample s = lights.sample_for_estimate(i, sp.point, dl::estimate_u(sp.point, i));
      const float cos_theta = glm::dot(sp.normal, s.wi);
      const double estimate = s.pdf > 0 && cos_theta > 0
                                  ? luminance(dl::PhongBsdf(h.grey).eval(sp.normal, s.wi, sp.wo) * s.Le *
                                              (cos_theta / s.pdf))
                                  : 0.0;
      EXPECT_TRUE(near(l.value[dl::kFeatureEstimate], estimate))
          << what << ": estimate " << l.value[dl::kFeatureEstimate] << " vs " << estimate;
      if (i == 4) {
        EXPECT_TRUE(near(l.value[dl::kFeaturePower], sun_power)) << what;
        EXPECT_TRUE(near(l.value[dl::kFeatureCosReceiver],
                         std::max(0.0, glm::dot(nd, dvec3(sun.direction)))))
            << what;
        EXPECT_EQ(l.value[dl::kFeatureDistance], dl::kUndefined) << what;
        EXPECT_EQ(l.value[dl::kFeatureCosLuminaire], dl::kUndefined) << what;
        EXPECT_EQ(l.value[dl::kFeatureSolidAngle], dl::kUndefined) << what;
        continue;
      }
      EXPECT_TRUE(near(l.value[dl::kFeaturePower], luminance(lights.power(i)))) << what;
      dvec3 centre;
      double cos_luminaire, solid_angle;
      if (i == 3) {
        centre = dvec3(ball.center);
        const double d = glm::length(centre - xd), r = ball.radius;
        cos_luminaire = 1.0;
        solid_angle = 2 * kPi * (1 - std::sqrt(1 - r * r / (d * d)));
      } else {
        const auto& t = i == 0 ? down : tilted;
        const dvec3 p0(t.p0), p1 = p0 + dvec3(t.e1), p2 = p0 + dvec3(t.e2);
        centre = (p0 + p1 + p2) / 3.0;
        const double c =
            -glm::dot(glm::normalize(glm::cross(p1 - p0, p2 - p0)), glm::normalize(centre - xd));
        cos_luminaire = t.emission.two_sided ? std::abs(c) : std::max(0.0, c);
        if (i == 1) (c > 0 ? front : back) += 1;
        solid_angle = triangle_solid_angle(xd, p0, p1, p2);
      }
      const double distance = glm::length(centre - xd);
      EXPECT_TRUE(near(l.value[dl::kFeatureDistance], distance)) << what;
      EXPECT_TRUE(near(l.value[dl::kFeatureCosReceiver],
                       std::max(0.0, glm::dot(nd, (centre - xd) / distance))))
          << what << ": " << l.value[dl::kFeatureCosReceiver];
      EXPECT_TRUE(near(l.value[dl::kFeatureCosLuminaire], cos_luminaire))
          << what << ": " << l.value[dl::kFeatureCosLuminaire] << " vs " << cos_luminaire;
      EXPECT_TRUE(near(l.value[dl::kFeatureSolidAngle], solid_angle))
          << what << ": " << l.value[dl::kFeatureSolidAngle] << " vs " << solid_angle;
    }
  }
  EXPECT_GE(checked, 14);
  EXPECT_GT(front, 0) << "the two-sided triangle was never seen from its front";
  EXPECT_GT(back, 0) << "the two-sided triangle was never seen from its back";
}

// In sun+union the sun is left out of the union: no features, no probability.
// With many luminaires the fitted floor is raised to N x 2^-20, so that no contributing share
// rounds away in the union's float CDF, whatever the parameters say.
TEST(FittedAlphasOnTheScenes, ManyLuminairesKeepEveryShareAboveTheCdfsResolution) {
  dl::SceneDescription d;
  constexpr int kSide = 48;  // 2 x 48 x 48 = 4608 small triangles facing down at y = 1
  for (int i = 0; i < kSide; ++i)
    for (int j = 0; j < kSide; ++j) {
      const float x = -1.0f + 2.0f * i / kSide, z = -1.0f + 2.0f * j / kSide, e = 2.0f / kSide;
      d.meshes.push_back(triangle({x, 1, z}, {x + e, 1, z}, {x, 1, z + e}, vec3(1.0f)));
      d.meshes.push_back(triangle({x + e, 1, z}, {x + e, 1, z + e}, {x, 1, z + e}, vec3(1.0f)));
    }
  d.camera.position = {0, 2, 3};
  d.camera.look_at = {0, 0, 0};
  const dl::Scene scene(d);
  const std::size_t n = scene.lights().size();
  ASSERT_GT(n, 4096u);
  dl::EstimatorOptions o = options(EstimatorMode::Union, AlphaStrategy::Fitted);
  o.model.theta = {10, 0, -10, 10, 0, 0, 0, dl::kMinFloor};  // concentrated
  const dl::DirectLighting direct(scene, o);
  const dl::Material white{"white", vec3(0.7f), vec3(0.0f), 1.0f};
  std::vector<float> alpha(n);
  dl::Rng rng(5, 5);
  for (const vec3 x : {vec3(0.0f), vec3(0.9f, 0.0f, -0.7f)}) {
    direct.alphas(shading_point(x, {0, 1, 0}, x + vec3(0, 1, 1), white), alpha);
    const float least = *std::min_element(alpha.begin(), alpha.end());
    const float most = *std::max_element(alpha.begin(), alpha.end());
    EXPECT_GE(least, 0x1p-20f * 0.999f) << "a share the float CDF could lose";
    EXPECT_GT(most, 20.0f / static_cast<float>(n))
        << "the parameters should concentrate alpha well above the uniform share";
  }
}

TEST(AlphaFeatures, TheSunIsNotInTheUnionOfSunPlusUnion) {
  const HandMade h;
  const dl::DirectLighting direct(h.scene,
                                  options(EstimatorMode::SunPlusUnion, AlphaStrategy::Fitted));
  const auto sp = shading_point({0.1f, 0, 0.05f}, {0, 1, 0}, {0, 2, 3}, h.grey);
  ASSERT_TRUE(h.scene.lights().can_contribute(4, sp.point, sp.normal));
  std::vector<LuminaireFeatures> f(5);
  std::vector<float> alpha(5);
  dl::Rng rng(1, 1);
  direct.features(sp, f);
  EXPECT_TRUE(f[4].is_sun);
  EXPECT_FALSE(f[4].contributes);
  for (float v : f[4].value) EXPECT_EQ(v, 0.0f);
  direct.alphas(sp, alpha);
  EXPECT_EQ(alpha[4], 0.0f);
  EXPECT_NEAR(alpha[0] + alpha[1] + alpha[2] + alpha[3], 1.0, 1e-6);
}

// --- 3. load_alpha_model ---------------------------------------------------------------------

std::string params_json(const std::string& parameters, const std::string& extra = "") {
  return R"({"objective": {"before": 3.5, "after": 1.25}, )" + extra + R"("parameters": )" +
         parameters + "}";
}

const char* kValid =
    R"({"estimate": 0.6, "power": 0.4, "distance": -1.5, "cos_receiver": 0.8,
        "cos_luminaire": 1.2, "solid_angle": 0.5, "sun": 2.0, "floor": 0.02})";

fs::path write_file(const fs::path& folder, const std::string& name, const std::string& text) {
  const fs::path p = folder / name;
  std::ofstream(p) << text;
  return p;
}

TEST(LoadAlphaModel, ReadsTheParametersOfAValidFile) {
  const fs::path dir = temp_dir("load_valid");
  const dl::AlphaModel m =
      dl::load_alpha_model(write_file(dir, "params.json", params_json(kValid)));
  EXPECT_EQ(m.theta, (Theta{0.6, 0.4, -1.5, 0.8, 1.2, 0.5, 2.0, 0.02}));
  // The ends of the floor's range, and integers.
  for (const char* floor : {"0.001", "1", "1.0"}) {
    const std::string p = R"({"estimate": 1, "power": -10, "distance": 10, "cos_receiver": 0,
        "cos_luminaire": 0, "solid_angle": 0, "sun": -20, "floor": )" +
                          std::string(floor) + "}";
    const dl::AlphaModel b = dl::load_alpha_model(write_file(dir, "ends.json", params_json(p)));
    EXPECT_EQ(b.theta, (Theta{1, -10, 10, 0, 0, 0, -20, std::stod(floor)})) << floor;
  }
  fs::remove_all(dir);
}

TEST(LoadAlphaModel, EveryErrorNamesTheFileAndTheParameter) {
  const fs::path dir = temp_dir("load_errors");
  struct Case {
    std::string name, text;
    std::vector<std::string> names;  // in the message besides the file
  };
  std::vector<Case> cases = {
      {"bad-json", R"({"parameters": {"estimate": )", {"JSON"}},
      {"empty", "", {"JSON"}},
      {"array", "[1, 2]", {"parameters"}},
      {"no-parameters", R"({"objective": 1})", {"parameters"}},
      {"parameters-not-an-object", R"({"parameters": [1, 2, 3]})", {"parameters"}},
      {"unknown-name",
       params_json(R"({"estimate": 1, "power": 0, "distance": 0,
          "cos_receiver": 0, "cos_luminaire": 0, "solid_angle": 0, "sun": 0, "floor": 0.1,
          "flor": 0.1})"),
       {"flor", "unknown"}},
      {"string",
       params_json(R"({"estimate": "1", "power": 0, "distance": 0, "cos_receiver": 0,
          "cos_luminaire": 0, "solid_angle": 0, "sun": 0, "floor": 0.1})"),
       {"estimate", "number"}},
      {"null",
       params_json(R"({"estimate": 1, "power": 0, "distance": null, "cos_receiver": 0,
          "cos_luminaire": 0, "solid_angle": 0, "sun": 0, "floor": 0.1})"),
       {"distance", "number"}},
      {"bool",
       params_json(R"({"estimate": 1, "power": 0, "distance": 0, "cos_receiver": 0,
          "cos_luminaire": 0, "solid_angle": 0, "sun": true, "floor": 0.1})"),
       {"sun", "number"}},
      {"overflow",
       params_json(R"({"estimate": 1, "power": 1e999, "distance": 0,
          "cos_receiver": 0, "cos_luminaire": 0, "solid_angle": 0, "sun": 0, "floor": 0.1})"),
       {"1e999"}},  // (a JSON parser's error: the value, not the name)
  };
  for (const char* floor : {"0", "0.0009", "-0.1", "1.5", "1.0000001"})
    cases.push_back({std::string("floor-") + floor,
                     params_json(R"({"estimate": 1, "power": 0, "distance": 0, "cos_receiver": 0,
          "cos_luminaire": 0, "solid_angle": 0, "sun": 0, "floor": )" +
                                 std::string(floor) + "}"),
                     {"floor", "0.001"}});
  // Each exponent and the sun's bias just outside dlfit's bounds.
  for (std::size_t k = 0; k < dl::kParameterFloor; ++k) {
    const double bound = k == dl::kParameterSun ? dl::kMaxSunBias : dl::kMaxExponent;
    for (const double v : {bound * 1.001, -bound * 1.001}) {
      std::string p = "{";
      for (std::size_t j = 0; j < dl::kParameterCount; ++j)
        p += (j ? ", \"" : "\"") + std::string(dl::kParameterNames[j]) +
             "\": " + (j == k ? std::to_string(v) : j == dl::kParameterFloor ? "0.1" : "0");
      cases.push_back({"range-" + std::string(dl::kParameterNames[k]) + (v > 0 ? "+" : "-"),
                       params_json(p + "}"),
                       {"'" + std::string(dl::kParameterNames[k]) + "'", "outside"}});
    }
  }
  // Each name missing in turn.
  for (std::string_view missing : dl::kParameterNames) {
    std::string p = "{";
    for (std::string_view name : dl::kParameterNames)
      if (name != missing) p += (p.size() > 1 ? ", \"" : "\"") + std::string(name) + "\": 0.5";
    cases.push_back({"missing-" + std::string(missing),
                     params_json(p + "}"),
                     {"'" + std::string(missing) + "'", "missing"}});
  }
  for (const Case& c : cases) {
    const fs::path file = write_file(dir, c.name + ".json", c.text);
    const std::string message = dltest::error_of([&] { dl::load_alpha_model(file.string()); });
    EXPECT_NE(message.find(file.string()), std::string::npos) << c.name << ": " << message;
    for (const std::string& name : c.names)
      EXPECT_NE(message.find(name), std::string::npos)
          << c.name << ": the message does not name '" << name << "': " << message;
  }
  // Issue 15: a 5,000-character unknown key is echoed cut, a duplicate key is refused, and a FIFO
  // is refused without blocking.
  const std::string long_key(5000, 'k');
  const fs::path long_file = write_file(dir, "long-key.json", params_json("{\"" + long_key + "\": 1}"));
  const std::string long_message = dltest::error_of([&] { dl::load_alpha_model(long_file.string()); });
  EXPECT_LT(long_message.size(), 600u) << long_message.substr(0, 600);
  EXPECT_NE(long_message.find("kkk..."), std::string::npos) << long_message.substr(0, 600);
  const fs::path twice = write_file(dir, "twice.json", R"({"parameters": {}, "parameters": {}})");
  EXPECT_NE(dltest::error_of([&] { dl::load_alpha_model(twice.string()); }).find("parameters"), std::string::npos);
  const fs::path fifo = dir / "fifo.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(dltest::error_of([&] { dl::load_alpha_model(fifo.string()); }).find("FIFO"), std::string::npos);
  const fs::path missing = dir / "nowhere.json";
  const std::string message = dltest::error_of([&] { dl::load_alpha_model(missing.string()); });
  EXPECT_NE(message.find(missing.string()), std::string::npos) << message;
  const std::string folder = dltest::error_of([&] { dl::load_alpha_model(dir.string()); });
  EXPECT_NE(folder.find(dir.string()), std::string::npos) << folder;
  fs::remove_all(dir);
}

// --- 4. The .dlref file ------------------------------------------------------------------------

// Offsets of docs/alpha_fitting.md, version 3; hand_built() has 2 lanes and 3 luminaires, so
// its lane tables are 20 bytes and its records' tree terms 12.
constexpr std::size_t kHeaderV3 = 48, kHeaderV2 = 40, kHeaderV1 = 32, kRecordHeader = 16, kEntry = 48;
constexpr std::size_t kTables = 4 * (2 + 3), kHeader = kHeaderV3 + kTables;
constexpr std::size_t kRecordExtra = 12 + 4 * 3;  // position, the sun's and 2 lanes' terms
constexpr std::size_t kOffVersion = 8, kOffFeatures = 12, kOffLights = 16, kOffSettings = 20,
                      kOffSamples = 24, kOffSceneHash = 32, kOffLeafSize = 40, kOffLanes = 44;
constexpr std::size_t kEntryFlags = 0, kEntryFeatures = 4, kEntryTreeBelow = 28, kEntryM1 = 32,
                      kEntryM2 = 40;
constexpr std::size_t kRecord = kRecordHeader + kRecordExtra + 3 * kEntry;

// Three luminaires (a triangle, a sphere, the sun) and three records, every kind of value.
dl::ReferenceData hand_built() {
  dl::ReferenceData d;
  d.lights = 3;
  d.samples = 64;
  d.scene_hash = "2f0e2e589f65ebb7";
  d.settings = dl::ReferenceSettings{EstimatorMode::SunPlusUnion, dl::TriangleSampling::UnitTriangle,
                                     dl::SphereSampling::Visible};
  d.points = {{7, 3, 5, {0.5f, -2.0f, 1e-30f}}, {-2, 0, 0, {0.0f, 0.0f, 0.0f}},
              {7, 1919, 1079, {-1e6f, 3.25f, 7.0f}}};
  // The tree's terms: two root lanes (the triangle's, the sphere's), the sun beside them.
  d.has_positions = true;
  d.tree_leaf_size = 1;
  d.lane_parent = {-1, -1};
  d.lane_of = {0, 1, -1};
  d.tree_terms = {2.5f, 1.0f, 0.125f, -1.0f, 3.0f, -1.0f, 0.0f, 0.0f, 1e-30f};
  for (int r = 0; r < 3; ++r)
    for (int i = 0; i < 3; ++i) {
      dl::ReferenceEntry e;
      e.tree_below = i == 2 ? 0.0f : i == 1 ? 0.5f : 1.0f;
      e.features.is_sun = i == 2;
      e.features.contributes = !(r == 1 && i == 1);  // one that does not contribute
      if (e.features.contributes) {
        e.features.value = {0.25f * (r + 1), 1e-30f, 3.5f, 0.0f, 1.0f, std::nextafter(0.0f, 1.0f)};
        if (i == 2)
          e.features.value[dl::kFeatureDistance] = e.features.value[dl::kFeatureCosLuminaire] =
              e.features.value[dl::kFeatureSolidAngle] = dl::kUndefined;
        e.m1 = r == 2 ? 0.0 : 0.1 * (i + 1) + 1.0 / 3.0;
        e.m2 = i == 0 ? e.m1 * e.m1 : e.m1 * e.m1 * 1.7 + 1e-300;  // m2 = m1^2 exactly, and more
      }
      d.entries.push_back(e);
    }
  return d;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
}

template <typename T>
void poke(std::string& bytes, std::size_t offset, T value) {
  ASSERT_LE(offset + sizeof(T), bytes.size());
  std::memcpy(bytes.data() + offset, &value, sizeof(T));
}

std::size_t entry_offset(std::uint32_t lights, std::size_t record, std::size_t luminaire) {
  return kHeader + record * (kRecordHeader + kRecordExtra + lights * kEntry) + kRecordHeader + kRecordExtra +
         luminaire * kEntry;
}

// The same data in the layout of version 1 or 2 (no positions, no tree terms, the entry's word at
// 28 reserved), built by hand from docs/alpha_fitting.md as older dlrenders wrote it.
std::string legacy_bytes(const dl::ReferenceData& d, std::uint32_t version, std::uint64_t hash) {
  std::string out("DLREFDAT");
  auto put = [&out](const auto& v) { out.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(version);
  put(std::uint32_t{6});
  put(d.lights);
  put(std::uint32_t{3u | 2u << 8 | 2u << 16});
  put(d.samples);
  if (version >= 2) put(hash);
  for (std::size_t r = 0; r < d.size(); ++r) {
    put(d.points[r].frame);
    put(d.points[r].x);
    put(d.points[r].y);
    put(std::uint32_t{0});
    for (const dl::ReferenceEntry& e : d.record(r)) {
      put(std::uint32_t{(e.features.contributes ? 1u : 0u) | (e.features.is_sun ? 2u : 0u)});
      for (float v : e.features.value) put(v);
      put(std::uint32_t{0});
      put(e.m1);
      put(e.m2);
    }
  }
  return out;
}

void expect_same(const dl::ReferenceData& a, const dl::ReferenceData& b) {
  ASSERT_EQ(a.lights, b.lights);
  ASSERT_EQ(a.samples, b.samples);
  EXPECT_EQ(a.scene_hash, b.scene_hash);
  EXPECT_EQ(a.settings.has_value(), b.settings.has_value());
  if (a.settings && b.settings) {
    EXPECT_TRUE(*a.settings == *b.settings);
  }
  ASSERT_EQ(a.points.size(), b.points.size());
  ASSERT_EQ(a.entries.size(), b.entries.size());
  EXPECT_EQ(a.has_positions, b.has_positions);
  EXPECT_EQ(a.tree_leaf_size, b.tree_leaf_size);
  EXPECT_EQ(a.lane_parent, b.lane_parent);
  EXPECT_EQ(a.lane_of, b.lane_of);
  ASSERT_EQ(a.tree_terms.size(), b.tree_terms.size());
  for (std::size_t k = 0; k < a.tree_terms.size(); ++k)
    EXPECT_EQ(std::bit_cast<std::uint32_t>(a.tree_terms[k]), std::bit_cast<std::uint32_t>(b.tree_terms[k])) << k;
  for (std::size_t r = 0; r < a.points.size(); ++r) {
    EXPECT_EQ(a.points[r].frame, b.points[r].frame);
    EXPECT_EQ(a.points[r].x, b.points[r].x);
    EXPECT_EQ(a.points[r].y, b.points[r].y);
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(std::bit_cast<std::uint32_t>(a.points[r].position[k]),
                std::bit_cast<std::uint32_t>(b.points[r].position[k])) << "record " << r;
  }
  for (std::size_t e = 0; e < a.entries.size(); ++e) {
    const dl::ReferenceEntry &x = a.entries[e], &y = b.entries[e];
    EXPECT_EQ(x.features.contributes, y.features.contributes) << e;
    EXPECT_EQ(x.features.is_sun, y.features.is_sun) << e;
    for (int k = 0; k < dl::kFeatureCount; ++k)
      EXPECT_EQ(std::bit_cast<std::uint32_t>(x.features.value[k]),
                std::bit_cast<std::uint32_t>(y.features.value[k]))
          << "entry " << e << ", feature " << k;
    EXPECT_EQ(x.tree_below, y.tree_below) << e;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(x.m1), std::bit_cast<std::uint64_t>(y.m1)) << e;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(x.m2), std::bit_cast<std::uint64_t>(y.m2)) << e;
  }
}

TEST(ReferenceFile, RoundTripsBitForBit) {
  const fs::path dir = temp_dir("round_trip");
  const dl::ReferenceData data = hand_built();
  const fs::path file = dir / "data.dlref";
  dl::write_reference_data(file.string(), data);
  const std::string bytes = bytes_of(file);
  ASSERT_EQ(bytes.size(), kHeader + 3 * kRecord);
  EXPECT_EQ(bytes.substr(0, 8), "DLREFDAT");
  std::uint32_t u[4];
  std::uint64_t samples;
  std::memcpy(u, bytes.data() + kOffVersion, sizeof u);
  std::memcpy(&samples, bytes.data() + kOffSamples, sizeof samples);
  EXPECT_EQ(u[0], 3u);
  EXPECT_EQ(u[1], 6u);
  EXPECT_EQ(u[2], 3u);
  EXPECT_EQ(u[3], 3u | 2u << 8 | 2u << 16);  // sun+union, unit-triangle, visible: each + 1
  EXPECT_EQ(samples, 64u);
  std::uint64_t hash;
  std::memcpy(&hash, bytes.data() + kOffSceneHash, sizeof hash);
  EXPECT_EQ(hash, 0x2f0e2e589f65ebb7u);
  // The second record's third entry, field by field at the documented offsets.
  const std::size_t e = entry_offset(3, 1, 2);
  std::uint32_t flags;
  float features[6];
  double m1;
  std::int32_t frame;
  std::memcpy(&flags, bytes.data() + e + kEntryFlags, 4);
  std::memcpy(features, bytes.data() + e + kEntryFeatures, sizeof features);
  std::memcpy(&m1, bytes.data() + e + kEntryM1, 8);
  std::memcpy(&frame, bytes.data() + kHeader + kRecord, 4);
  EXPECT_EQ(flags, 3u);  // contributes, the sun
  EXPECT_EQ(features[dl::kFeatureDistance], -1.0f);
  EXPECT_EQ(m1, data.entries[5].m1);
  EXPECT_EQ(frame, -2);
  // Version 3's fields: the tree's leaf size, lanes and tables; the third record's position and
  // terms; the first record's sphere's tree_below.
  std::uint32_t tree[2];
  std::int32_t tables[5];
  float position[3], terms[3], below;
  std::memcpy(tree, bytes.data() + kOffLeafSize, sizeof tree);
  std::memcpy(tables, bytes.data() + kHeaderV3, sizeof tables);
  std::memcpy(position, bytes.data() + kHeader + 2 * kRecord + kRecordHeader, sizeof position);
  std::memcpy(terms, bytes.data() + kHeader + 2 * kRecord + kRecordHeader + 12, sizeof terms);
  std::memcpy(&below, bytes.data() + entry_offset(3, 0, 1) + kEntryTreeBelow, 4);
  EXPECT_EQ(tree[0], 1u);
  EXPECT_EQ(tree[1], 2u);
  EXPECT_EQ(tables[0], -1);
  EXPECT_EQ(tables[1], -1);
  EXPECT_EQ(tables[2], 0);
  EXPECT_EQ(tables[3], 1);
  EXPECT_EQ(tables[4], -1);
  EXPECT_EQ(position[0], -1e6f);
  EXPECT_EQ(position[2], 7.0f);
  EXPECT_EQ(terms[0], 0.0f);
  EXPECT_EQ(terms[2], 1e-30f);
  EXPECT_EQ(below, 0.5f);

  const dl::ReferenceData back = dl::read_reference_data(file.string());
  expect_same(back, data);
  // And written again, the same bytes; no temporary file left beside it.
  dl::write_reference_data((dir / "again.dlref").string(), back);
  EXPECT_EQ(bytes_of(dir / "again.dlref"), bytes);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
  fs::remove_all(dir);
}

// Versions 1 (no scene hash: a 32-byte header) and 2 (no positions, no tree terms) still read:
// version 1 as data from no known scene, both without positions.
TEST(ReferenceFile, VersionOneStillReads) {
  const fs::path dir = temp_dir("version1");
  dl::ReferenceData expected = hand_built();
  expected.has_positions = false;
  expected.tree_leaf_size = 0;
  expected.lane_parent.clear();
  expected.lane_of.clear();
  expected.tree_terms.clear();
  for (dl::ReferencePoint& p : expected.points) p.position = glm::vec3(0.0f);
  for (dl::ReferenceEntry& e : expected.entries) e.tree_below = 0.0f;
  const std::string v1 = legacy_bytes(expected, 1, 0);
  ASSERT_EQ(v1.size(), kHeaderV1 + 3 * (kRecordHeader + 3 * kEntry));
  write_bytes(dir / "v1.dlref", v1);
  const dl::ReferenceData back = dl::read_reference_data((dir / "v1.dlref").string());
  EXPECT_EQ(back.scene_hash, "");
  dl::ReferenceData without_hash = expected;
  without_hash.scene_hash.clear();
  expect_same(back, without_hash);
  write_bytes(dir / "v2.dlref", legacy_bytes(expected, 2, 0x2f0e2e589f65ebb7u));
  expect_same(dl::read_reference_data((dir / "v2.dlref").string()), expected);
  fs::remove_all(dir);
}

TEST(ReferenceFile, NoRecordsReadsAsEmpty) {
  const fs::path dir = temp_dir("empty");
  dl::ReferenceData d;
  d.lights = 17;
  d.samples = 5;
  dl::write_reference_data((dir / "empty.dlref").string(), d);
  EXPECT_EQ(fs::file_size(dir / "empty.dlref"), kHeaderV3);  // no tree terms: no lane tables
  const dl::ReferenceData back = dl::read_reference_data((dir / "empty.dlref").string());
  EXPECT_EQ(back.size(), 0u);
  EXPECT_EQ(back.lights, 17u);
  EXPECT_EQ(back.samples, 5u);
  EXPECT_TRUE(back.entries.empty());
  fs::remove_all(dir);
}

TEST(ReferenceFile, TheWriterRefusesWhatItCannotWrite) {
  const fs::path dir = temp_dir("writer");
  dl::ReferenceData none;
  none.samples = 1;
  const std::string a = (dir / "none.dlref").string();
  EXPECT_NE(dltest::error_of([&] { dl::write_reference_data(a, none); }).find(a), std::string::npos);
  dl::ReferenceData short_entries = hand_built();
  short_entries.entries.pop_back();
  const std::string b = (dir / "short.dlref").string();
  EXPECT_NE(dltest::error_of([&] { dl::write_reference_data(b, short_entries); }).find(b),
            std::string::npos);
  dl::ReferenceData bad_hash = hand_built();
  bad_hash.scene_hash = "2F0E";  // not 16 lowercase hex digits
  const std::string h = (dir / "hash.dlref").string();
  EXPECT_NE(dltest::error_of([&] { dl::write_reference_data(h, bad_hash); }).find("scene hash"), std::string::npos);
  const std::string c = (dir / "no" / "such" / "folder.dlref").string();
  EXPECT_NE(dltest::error_of([&] { dl::write_reference_data(c, hand_built()); }).find(c),
            std::string::npos);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 0)
      << "a file or a temporary file was left";
  fs::remove_all(dir);
}

TEST(ReferenceFile, TheReaderRefusesEveryDefectNamingTheFileAndWhatIsWrong) {
  const fs::path dir = temp_dir("reader");
  const fs::path good = dir / "good.dlref";
  dl::write_reference_data(good.string(), hand_built());
  const std::string bytes = bytes_of(good);
  const std::size_t e01 = entry_offset(3, 0, 1), e12 = entry_offset(3, 1, 2),
                    e11 = entry_offset(3, 1, 1), e20 = entry_offset(3, 2, 0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double dnan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    std::string name;
    std::function<void(std::string&)> edit;
    std::vector<std::string> names;  // in the message besides the file
  };
  const std::vector<Case> cases = {
      {"magic", [](std::string& b) { b[3] = 'X'; }, {"DLREFDAT"}},
      {"empty-file", [](std::string& b) { b.clear(); }, {"DLREFDAT"}},
      {"short-header", [](std::string& b) { b.resize(20); }, {"DLREFDAT"}},
      {"short-v3-header", [](std::string& b) { b.resize(44); }, {"48 bytes"}},
      {"short-v2-header",
       [](std::string& b) {
         poke<std::uint32_t>(b, kOffVersion, 2);
         b.resize(36);
       },
       {"40 bytes"}},
      {"version", [](std::string& b) { poke<std::uint32_t>(b, kOffVersion, 4); }, {"version 4"}},
      {"leaf-size", [](std::string& b) { poke<std::uint32_t>(b, kOffLeafSize, 65); }, {"leaf size 65"}},
      {"too-many-lanes", [](std::string& b) { poke<std::uint32_t>(b, kOffLanes, 21); }, {"21 weighted lanes"}},
      {"lanes-without-tree", [](std::string& b) { poke<std::uint32_t>(b, kOffLeafSize, 0); }, {"lanes"}},
      {"lane-parent-after", [](std::string& b) { poke<std::int32_t>(b, kHeaderV3 + 4, 1); }, {"lane 1", "parent"}},
      {"lane-of-past-the-lanes",
       [](std::string& b) { poke<std::int32_t>(b, kHeaderV3 + 8 + 8, 2); },
       {"luminaire 2", "lane 2"}},
      {"nan-position",
       [nan](std::string& b) { poke<float>(b, kHeader + kRecord + kRecordHeader + 4, nan); },
       {"record 1", "position"}},
      {"negative-tree-term",
       [](std::string& b) { poke<float>(b, kHeader + kRecordHeader + 12 + 4, -0.5f); },
       {"record 0", "tree term 1"}},
      {"tree-below-above-1",
       [&](std::string& b) { poke<float>(b, e12 + kEntryTreeBelow, 2.0f); },
       {"record 1, luminaire 2", "tree_below"}},
      {"version-0", [](std::string& b) { poke<std::uint32_t>(b, kOffVersion, 0); }, {"version 0"}},
      {"feature-count",
       [](std::string& b) { poke<std::uint32_t>(b, kOffFeatures, 7); },
       {"7 features"}},
      {"no-lights",
       [](std::string& b) { poke<std::uint32_t>(b, kOffLights, 0); },
       {"0 luminaires"}},
      {"lights-disagree-with-size",
       [](std::string& b) { poke<std::uint32_t>(b, kOffLights, 2); },
       {"whole number"}},
      {"header-settings-mode",
       [](std::string& b) { poke<std::uint32_t>(b, kOffSettings, 0x030304u); },
       {"settings"}},
      {"header-settings-partial",
       [](std::string& b) { poke<std::uint32_t>(b, kOffSettings, 0x000002u); },
       {"settings"}},
      {"header-settings-high-byte",
       [](std::string& b) { poke<std::uint32_t>(b, kOffSettings, 0x01030302u); },
       {"settings"}},
      {"no-samples", [](std::string& b) { poke<std::uint64_t>(b, kOffSamples, 0); }, {"0 samples"}},
      {"truncated", [](std::string& b) { b.resize(b.size() - 7); }, {"truncated", "whole number"}},
      {"truncated-record", [](std::string& b) { b.resize(b.size() - kRecord + 1); }, {"whole number"}},
      {"padded", [](std::string& b) { b.push_back('\0'); }, {"whole number"}},
      {"record-reserved",
       [](std::string& b) {
         poke<std::uint32_t>(b, kHeader + 2 * kRecord + 12, 9);
       },
       {"record 2", "reserved"}},
      {"flag-bits",
       [&](std::string& b) { poke<std::uint32_t>(b, e12 + kEntryFlags, 3u | 4u); },
       {"record 1, luminaire 2", "flag"}},
      {"flag-high-bit",
       [&](std::string& b) { poke<std::uint32_t>(b, e01 + kEntryFlags, 1u | 0x80000000u); },
       {"record 0, luminaire 1", "flag"}},
      {"nan-feature",
       [&](std::string& b) {
         poke<float>(b, e01 + kEntryFeatures + 4 * dl::kFeatureSolidAngle, nan);
       },
       {"record 0, luminaire 1", "solid_angle"}},
      {"infinite-feature",
       [&](std::string& b) {
         poke<float>(b, e20 + kEntryFeatures + 4 * dl::kFeaturePower,
                     std::numeric_limits<float>::infinity());
       },
       {"record 2, luminaire 0", "power"}},
      {"negative-feature",
       [&](std::string& b) {
         poke<float>(b, e01 + kEntryFeatures + 4 * dl::kFeatureDistance, -0.5f);
       },
       {"record 0, luminaire 1", "distance"}},
      {"minus-two-feature",
       [&](std::string& b) {
         poke<float>(b, e12 + kEntryFeatures + 4 * dl::kFeatureEstimate, -2.0f);
       },
       {"record 1, luminaire 2", "estimate"}},
      {"tree-below-nan",
       [&](std::string& b) { poke<float>(b, e01 + kEntryTreeBelow, nan); },
       {"record 0, luminaire 1", "tree_below"}},
      {"nan-m1",
       [&](std::string& b) { poke<double>(b, e01 + kEntryM1, dnan); },
       {"record 0, luminaire 1", "finite"}},
      {"infinite-m2",
       [&](std::string& b) {
         poke<double>(b, e01 + kEntryM2, std::numeric_limits<double>::infinity());
       },
       {"record 0, luminaire 1", "finite"}},
      {"negative-m1",
       [&](std::string& b) {
         poke<double>(b, e01 + kEntryM1, -0.25);  // m2 >= m1^2 still
       },
       {"record 0, luminaire 1", "negative"}},
      {"negative-m2",
       [&](std::string& b) { poke<double>(b, e20 + kEntryM2, -1e-300); },
       {"record 2, luminaire 0", "negative"}},
      {"m2-below-m1-squared",
       [&](std::string& b) {
         const double m1 = hand_built().entries[1].m1;
         poke<double>(b, e01 + kEntryM2, m1 * m1 * 0.999);
       },
       {"record 0, luminaire 1", "second moment"}},
      {"moments-without-contribution",
       [&](std::string& b) {
         poke<double>(b, e11 + kEntryM1, 0.5);
         poke<double>(b, e11 + kEntryM2, 0.5);
       },
       {"record 1, luminaire 1", "does not contribute"}},
      {"m2-without-contribution",
       [&](std::string& b) { poke<double>(b, e11 + kEntryM2, 1e-9); },
       {"record 1, luminaire 1", "does not contribute"}},
  };
  for (const Case& c : cases) {
    std::string edited = bytes;
    c.edit(edited);
    ASSERT_NE(edited, bytes) << c.name;
    const fs::path file = dir / (c.name + ".dlref");
    write_bytes(file, edited);
    const std::string message = dltest::error_of([&] { dl::read_reference_data(file.string()); });
    EXPECT_NE(message.find(file.string()), std::string::npos) << c.name << ": " << message;
    for (const std::string& name : c.names)
      EXPECT_NE(message.find(name), std::string::npos)
          << c.name << ": the message does not name '" << name << "': " << message;
  }
  // What the reader accepts: -1 for any feature, and m2 a rounding below m1^2.
  {
    std::string edited = bytes;
    poke<float>(edited, e01 + kEntryFeatures + 4 * dl::kFeatureEstimate, -1.0f);
    const double m1 = hand_built().entries[1].m1;
    poke<double>(edited, e01 + kEntryM2, m1 * m1 * (1 - 1e-12));
    write_bytes(dir / "accepted.dlref", edited);
    const dl::ReferenceData d = dl::read_reference_data((dir / "accepted.dlref").string());
    EXPECT_EQ(d.entries[1].features.value[dl::kFeatureEstimate], -1.0f);
  }
  const fs::path missing = dir / "nowhere.dlref";
  EXPECT_NE(dltest::error_of([&] { dl::read_reference_data(missing.string()); }).find(missing.string()),
            std::string::npos);
  const fs::path folder = dir / "folder.dlref";
  fs::create_directory(folder);
  EXPECT_NE(dltest::error_of([&] { dl::read_reference_data(folder.string()); }).find(folder.string()),
            std::string::npos);
  fs::remove_all(dir);
}

// --- 5. gather_reference ---------------------------------------------------------------------

dl::ReferenceOptions reference_options(EstimatorMode mode, int pixels, int samples,
                                       std::uint64_t seed, int threads = 2) {
  dl::ReferenceOptions o;
  o.pixels = pixels;
  o.samples = samples;
  o.seed = seed + seed_offset();
  o.threads = threads;
  o.frame = 12;
  o.estimator.mode = mode;
  return o;
}

// Checks every record for what the file format promises and returns how many luminaires had a
// positive first moment.
int check_records(const dl::Scene& scene, const dl::ReferenceData& d, EstimatorMode mode,
                  const std::string& what) {
  const dl::LightSet& lights = scene.lights();
  const dl::Camera& c = scene.camera();
  EXPECT_EQ(d.lights, lights.size()) << what;
  EXPECT_EQ(d.entries.size(), d.size() * d.lights) << what;
  int positive = 0;
  for (std::size_t r = 0; r < d.size(); ++r) {
    const dl::ReferencePoint& p = d.points[r];
    EXPECT_EQ(p.frame, 12) << what;
    EXPECT_TRUE(p.x >= 0 && p.x < c.resolution.x && p.y >= 0 && p.y < c.resolution.y)
        << what << ", record " << r << ": pixel (" << p.x << ", " << p.y << ")";
    for (std::size_t i = 0; i < d.lights; ++i) {
      const dl::ReferenceEntry& e = d.record(r)[i];
      const bool sun = std::holds_alternative<dl::SunLuminaire>(lights[i]);
      EXPECT_EQ(e.features.is_sun, sun) << what;
      if (sun && mode == EstimatorMode::SunPlusUnion) {
        EXPECT_FALSE(e.features.contributes) << what << ": the sun in sun+union";
      }
      EXPECT_TRUE(std::isfinite(e.m1) && e.m1 >= 0 && e.m2 >= e.m1 * e.m1) << what << ", " << r;
      if (!e.features.contributes) {
        EXPECT_EQ(e.m1, 0.0) << what;
        EXPECT_EQ(e.m2, 0.0) << what;
        for (float v : e.features.value) EXPECT_EQ(v, 0.0f) << what;
      } else {
        for (float v : e.features.value) EXPECT_TRUE(v >= 0 || v == dl::kUndefined) << what;
      }
      positive += e.m1 > 0;
    }
  }
  return positive;
}

TEST(GatherReference, DeterministicAtAnyThreadCountAndWellFormed) {
  const dl::Scene scene(paper_scene("sunroom.json", {32, 24}));
  const std::size_t sun = scene.lights().size() - 1;
  ASSERT_TRUE(std::holds_alternative<dl::SunLuminaire>(scene.lights()[sun]));
  for (EstimatorMode mode : {EstimatorMode::Union, EstimatorMode::SunPlusUnion}) {
    const std::string what(dl::to_string(mode));
    dl::RenderStats stats;
    // Enough pixels for the thin sunlit stripe on the floor (some 0.3 % of the view) to get some.
    constexpr int pixels = 4000;
    const dl::ReferenceData a =
        dl::gather_reference(scene, reference_options(mode, pixels, 4, 5, 1));
    const dl::ReferenceData b =
        dl::gather_reference(scene, reference_options(mode, pixels, 4, 5, 2), &stats);
    expect_same(a, b);
    EXPECT_EQ(a.samples, 4u);
    EXPECT_GT(a.size(), pixels * 9 / 10) << what;  // a room: almost every ray hits
    EXPECT_LE(a.size(), std::size_t(pixels)) << what;
    EXPECT_EQ(stats.camera_rays, std::uint64_t(pixels));
    EXPECT_GT(stats.shadow_rays, 0u);
    EXPECT_GT(check_records(scene, a, mode, what), pixels) << what;
    // The seed matters; the sun contributes (somewhere) only when it is in the union.
    const dl::ReferenceData c = dl::gather_reference(scene, reference_options(mode, pixels, 4, 6));
    auto pixels_of = [](const dl::ReferenceData& d) {
      std::vector<std::pair<int, int>> p;
      for (const dl::ReferencePoint& q : d.points) p.push_back({q.x, q.y});
      return p;
    };
    EXPECT_NE(pixels_of(c), pixels_of(a)) << what;
    // So does the frame (render.h): the frames of a static shot add data instead of repeating it.
    dl::ReferenceOptions next = reference_options(mode, pixels, 4, 5);
    next.frame = 13;
    const dl::ReferenceData e = dl::gather_reference(scene, next);
    EXPECT_NE(pixels_of(e), pixels_of(a)) << what;
    EXPECT_EQ(e.points[0].frame, 13);
    int sunlit = 0;
    for (std::size_t r = 0; r < a.size(); ++r) sunlit += a.record(r)[sun].m1 > 0;
    if (mode == EstimatorMode::Union)
      EXPECT_GT(sunlit, 0);
    else
      EXPECT_EQ(sunlit, 0);
  }
}

// The mean over records of sum_i m1_i estimates the mean direct luminance over the hit points;
// it does not depend on the samples behind each moment (independent seeds).
TEST(GatherReference, FirstMomentsDoNotDependOnTheSampleCount) {
  Agreement agree(kShareSampleCounts);
  for (const char* file : {"cornell2.json", "spheres.json", "cornell32.json"}) {
    const dl::Scene scene(paper_scene(file, {24, 24}));
    auto mean = [&](int samples, std::uint64_t seed, double* variance) {
      const dl::ReferenceData d =
          dl::gather_reference(scene, reference_options(EstimatorMode::Union, 4000, samples, seed));
      check_records(scene, d, EstimatorMode::Union, file);
      double s = 0, s2 = 0;
      for (std::size_t r = 0; r < d.size(); ++r) {
        double sum = 0;
        for (const dl::ReferenceEntry& e : d.record(r)) sum += e.m1;
        s += sum;
        s2 += sum * sum;
      }
      const double n = double(d.size()), m = s / n;
      *variance = (s2 / n - m * m) / (n - 1);
      return m;
    };
    double v1, v64;
    const double m1 = mean(1, 1, &v1), m64 = mean(64, 2, &v64);
    agree.check(std::string(file) + ": mean of sum_i m1, 1 sample vs 64", m1, v1, m64, v64);
  }
}

// A random pixel with a random point in it is what the image's mean averages over: on a view
// where no luminaire is seen directly, the mean of sum_i m1_i over the reference's camera rays
// (0 for those that miss, as in the image) and the mean luminance of the per-light render
// estimate the same number.
TEST(GatherReference, FirstMomentsAgreeWithThePerLightRender) {
  Agreement agree(kShareAgainstRender);
  dl::SceneDescription d = paper_scene("cornell32.json", {16, 16});
  d.camera.look_at = {0.0f, 0.5f, 0.0f};  // below the lamps, as in estimator_test
  const dl::Scene scene(d);
  constexpr int rays = 20000;
  const dl::ReferenceData ref =
      dl::gather_reference(scene, reference_options(EstimatorMode::Union, rays, 4, 3));
  ASSERT_GT(ref.size(), rays / 2u);
  double s = 0, s2 = 0;
  for (std::size_t r = 0; r < ref.size(); ++r) {
    double sum = 0;
    for (const dl::ReferenceEntry& e : ref.record(r)) sum += e.m1;
    s += sum;
    s2 += sum * sum;
  }
  const double n = rays, m = s / n, vm = (s2 / n - m * m) / (n - 1);

  dl::RenderOptions o;
  o.spp = 64;
  o.seed = 4 + seed_offset();
  o.threads = 2;
  o.estimator.mode = EstimatorMode::PerLight;
  const dl::Film film = dl::render(scene, o);
  double mean = 0, sd = 0;
  for (std::size_t p = 0; p < film.mean.size(); ++p) {
    mean += luminance(film.mean[p]);
    // The luminance's variance with the channels' correlation unknown: at most (sum w_c sd_c)^2.
    const vec3 v = film.mean_variance[p];
    const double s_p = 0.2126 * std::sqrt(double(v.x)) + 0.7152 * std::sqrt(double(v.y)) +
                       0.0722 * std::sqrt(double(v.z));
    sd += s_p * s_p;
  }
  const double pixels = double(film.mean.size());
  agree.check("cornell32 below the lamps: records' mean of sum_i m1 vs the per-light image", m, vm,
              mean / pixels, sd / (pixels * pixels));
}

TEST(GatherReference, NoPixelsGiveNoRecords) {
  const dl::Scene scene(paper_scene("cornell2.json", {8, 8}));
  const dl::ReferenceData d =
      dl::gather_reference(scene, reference_options(EstimatorMode::Union, 0, 4, 1));
  EXPECT_EQ(d.size(), 0u);
  EXPECT_EQ(d.lights, scene.lights().size());
}

// The progress callback ends at 1 as the render's does, also when some camera rays miss.
TEST(GatherReference, ProgressEndsAtOneWhenRaysMiss) {
  dl::SceneDescription d;
  dl::TriangleMesh floor;
  floor.positions = {{-1, 0, -1}, {-1, 0, 1}, {1, 0, 1}, {1, 0, -1}};
  floor.indices = {{0, 1, 2}, {0, 2, 3}};
  d.meshes.push_back(floor);
  d.meshes.push_back(
      triangle({-0.3f, 1.0f, -0.3f}, {0.3f, 1.0f, -0.3f}, {0.0f, 1.0f, 0.3f}, vec3(5.0f)));
  d.camera.position = {0, 1, 3};
  d.camera.look_at = {0, 0, 0};
  d.camera.resolution = {16, 16};
  const dl::Scene scene(d);
  dl::ReferenceOptions o = reference_options(EstimatorMode::Union, 500, 2, 1);
  double last = -1;
  int calls = 0;
  o.progress = [&](double f) {
    last = f;  // (the callback is called under a lock)
    ++calls;
  };
  const dl::ReferenceData data = dl::gather_reference(scene, o);
  ASSERT_LT(data.size(), 400u) << "the sky should take a good part of the view";
  ASSERT_GT(data.size(), 50u);
  EXPECT_GT(calls, 0);
  EXPECT_EQ(last, 1.0) << "progress stopped at " << last << " with " << 500 - data.size()
                       << " of 500 rays missing";
}

}  // namespace
