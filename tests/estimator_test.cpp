// Statistical tests of the direct-lighting estimators, never by eye (tests/test_support.h: z-tests
// with the samples' own variance, Sidak-corrected), on rendered films and at single shading points:
//   1. union and sun+union, with every alpha strategy and the false-zero guard, agree with
//      per-light on every paper scene: the image mean and 20 probe pixels, per channel; so does
//      union with K = 4 shadow rays (and, on cornell2, per-light with K = 4 against K = 1); so do
//      union and sun+union with the `fitted` strategy for two non-trivial parameter sets, one of
//      them extreme with the smallest floor (and on sunroom, unguarded `center` fails the same
//      comparisons at the same samples: they can tell a biased estimator);
//   2. Figure 10 (scenes/figure10.json): without the guard, `center` and `estimate` lose the light
//      of a luminaire whose centre (or random point) is behind the tangent plane; with it they
//      agree with per-light;
//   3. on sunroom, sun+union agrees with union, and the sun sampled inside the union agrees with
//      per-light;
//   4. degenerate cases: no luminaires, none that can contribute, zero emission (static and
//      animated), shading points on luminaires, and the invariants of the alpha distribution;
//   5. K = 4 shadow rays have a lower variance than K = 1 at equal spp;
//   6. estimated alpha has a lower variance than uniform alpha on cornell32.
// Two independent estimates a, b with variances va, vb agree if |a - b| <= z sqrt(va + vb); z is
// Sidak-corrected over every comparison of the suite (kComparisons) for a family-wise false-alarm
// rate of 0.001. Fixed seeds throughout: a correct implementation passes deterministically.
// Rare large samples make a pixel's sample variance unreliable (see `pooled`); the sample counts
// are chosen so that the bound holds with margin, which two environment variables help check:
// DL_ESTIMATOR_TEST_SEED=n shifts every seed, and DL_ESTIMATOR_TEST_ALL_PIXELS=1 prints, for each
// comparison of two films, the largest deviation over all pixels (printed only, not asserted).

#include <directlight/animation.h>
#include <directlight/camera.h>
#include <directlight/direct_lighting.h>
#include <directlight/render.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <optional>
#include <ostream>
#include <span>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

namespace {

namespace fs = std::filesystem;
using dltest::paper_scene;
using dltest::scene_file;
using dltest::surface_points;
using dl::AlphaStrategy;
using dl::EstimatorMode;
using dl::EstimatorOptions;
using glm::dvec3;
using glm::vec3;

// --- The significance of the suite ---------------------------------------------------------

// An upper bound on the comparisons made by all tests together; each test checks that it stays
// within its share (the kShare* constants below), so the bound cannot silently go stale.
// 3 channels x (image mean + 20 pixels) per pair of films; at most 11 pairs per paper scene
// (sunroom: 5 union, 5 sun+union, union with K = 4). With `fitted`, at most 2 more pairs per
// scene for the moderate parameters (sunroom: union and sun+union), and for the extreme ones the
// image means alone (3 channels, 2 films; see kFittedResolution).
constexpr int kShareAgreementPerScene = 11 * 3 * 21;
constexpr int kShareFittedModerate = 2 * 3 * 21;
constexpr int kShareFittedExtreme = 2 * 3;
constexpr int kShareFittedPerScene = kShareFittedModerate + kShareFittedExtreme;
constexpr int kShareFigure10Films = 2 * 3 * 21;
constexpr int kShareFigure10Point = 40;
constexpr int kShareSunroom = 3 * 3 * 21 + 30;  // sun+union vs union at 4, 1 and 16 sun rays; points
constexpr int kShareZeroEmission = 3 * 21;
constexpr int kShareOnALuminaire = 30;
constexpr int kShareVariance = 2 * 3;
constexpr int kComparisons = 5 * (kShareAgreementPerScene + kShareFittedPerScene) +
                             kShareFigure10Films + kShareFigure10Point + kShareSunroom +
                             kShareZeroEmission + kShareOnALuminaire + kShareVariance;
constexpr double kFamilySignificance = 1e-3;

// The two-sided normal quantile for the per-comparison significance 1 - (1 - 0.001)^(1/n).
double z_bound() {
  static const double z = dltest::sidak_z(kComparisons, kFamilySignificance);
  return z;
}

// Comparisons of pairs of independent estimates, counted, with the largest |a - b| / sigma seen.
class Agreement {
 public:
  explicit Agreement(int share) : share_(share) {}
  ~Agreement() {
    EXPECT_LE(made_, share_) << "more comparisons than this test's share of kComparisons";
    std::printf("  [%d comparisons, z = %.3f, largest |a - b| / sigma = %.2f]\n", made_, z_bound(),
                worst_);
  }

  // a and b (variances va, vb) agree within the Sidak bound; both exact (variance 0): equal.
  void check(const std::string& what, double a, double va, double b, double vb) {
    ++made_;
    const double sigma = std::sqrt(va + vb);
    if (!(sigma > 0)) {
      EXPECT_EQ(a, b) << what << ": both have variance 0";
      return;
    }
    const double r = std::abs(a - b) / sigma;
    worst_ = std::max(worst_, r);
    EXPECT_LE(std::abs(a - b), z_bound() * sigma)
        << what << ": " << a << " (variance " << va << ") vs " << b << " (variance " << vb
        << "), bound " << z_bound() * sigma << " (" << r << " sigma)";
  }

  void check(const std::string& what, const dvec3& a, const dvec3& va, const dvec3& b,
             const dvec3& vb) {
    for (int c = 0; c < 3; ++c)
      check(what + " channel " + std::to_string(c), a[c], va[c], b[c], vb[c]);
  }

  // Two films of one scene: the image mean and the probe pixels, each channel.
  void films(const std::string& what, const dl::Film& a, const dl::Film& b);

 private:
  int share_;
  int made_ = 0;
  double worst_ = 0;
};

// --- Films ---------------------------------------------------------------------------------

struct ImageMean {
  dvec3 mean{0.0};
  dvec3 variance{0.0};  // of the mean: the pixels are independent
};

// The mean over the pixels where mask is true (all if empty).
ImageMean image_mean(const dl::Film& f, const std::vector<bool>& mask = {}) {
  ImageMean m;
  double n = 0;
  for (std::size_t p = 0; p < f.mean.size(); ++p) {
    if (!mask.empty() && !mask[p]) continue;
    m.mean += dvec3(f.mean[p]);
    m.variance += dvec3(f.mean_variance[p]);
    ++n;
  }
  m.mean /= n;
  m.variance /= n * n;
  return m;
}

// Twenty fixed probe pixels: a 5 x 4 grid over the image.
std::vector<glm::ivec2> probe_pixels(int w, int h) {
  std::vector<glm::ivec2> p;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 5; ++i) p.push_back({(2 * i + 1) * w / 10, (2 * j + 1) * h / 8});
  return p;
}

void Agreement::films(const std::string& what, const dl::Film& a, const dl::Film& b) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  const ImageMean ma = image_mean(a), mb = image_mean(b);
  check(what + ", image mean", ma.mean, ma.variance, mb.mean, mb.variance);
  if (std::getenv("DL_ESTIMATOR_TEST_ALL_PIXELS")) {
    double worst = 0;
    std::size_t where = 0;
    for (std::size_t p = 0; p < a.mean.size(); ++p)
      for (int c = 0; c < 3; ++c) {
        const double sg = std::sqrt(double(a.mean_variance[p][c]) + double(b.mean_variance[p][c]));
        const double r = sg > 0 ? std::abs(double(a.mean[p][c]) - double(b.mean[p][c])) / sg : 0;
        if (r > worst) {
          worst = r;
          where = p;
        }
      }
    std::printf("    all pixels: %-50s worst %.2f at (%zu, %zu)\n", what.c_str(), worst,
                where % a.width, where / a.width);
  }
  for (const glm::ivec2& q : probe_pixels(a.width, a.height)) {
    const std::size_t p = std::size_t(q.y) * a.width + q.x;
    check(what + ", pixel (" + std::to_string(q.x) + ", " + std::to_string(q.y) + ")",
          dvec3(a.mean[p]), dvec3(a.mean_variance[p]), dvec3(b.mean[p]), dvec3(b.mean_variance[p]));
  }
}

bool finite(const vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

void expect_finite(const dl::Film& f, const std::string& what) {
  std::size_t bad = 0;
  for (std::size_t p = 0; p < f.mean.size(); ++p)
    bad += !finite(f.mean[p]) || !finite(f.mean_variance[p]) || f.mean[p].x < 0 ||
           f.mean[p].y < 0 || f.mean[p].z < 0;
  EXPECT_EQ(bad, 0u) << what << ": pixels that are negative, NaN or infinite";
}

EstimatorOptions estimator(EstimatorMode mode, AlphaStrategy alpha = AlphaStrategy::Estimate,
                           bool guard = true, int shadow_rays = 1) {
  EstimatorOptions e;
  e.mode = mode;
  e.alpha = alpha;
  e.false_zero_guard = guard;
  e.shadow_rays = shadow_rays;
  return e;
}

const EstimatorOptions kPerLight = estimator(EstimatorMode::PerLight);

std::uint64_t seed_offset() {
  const char* s = std::getenv("DL_ESTIMATOR_TEST_SEED");
  return s ? std::stoull(s) * 1000003ull : 0;
}

dl::Film render(const dl::Scene& scene, const EstimatorOptions& e, int spp, std::uint64_t seed) {
  dl::RenderOptions o;
  o.spp = spp;
  o.seed = seed + seed_offset();
  o.threads = 2;
  o.estimator = e;
  return dl::render(scene, o);
}

// The numbers of sample i of a point estimate: independent, so that the samples' own variance is
// that of their mean (the renders test the sobol sampler).
dl::Sampler point_sampler(std::uint64_t seed, int i) {
  return dl::Sampler(dl::Rng::for_sample(seed + seed_offset(), 0, static_cast<std::uint64_t>(i)));
}

// A render as two independent halves of spp / 2 samples, pooled: the mean of the two, with the
// variance of that mean estimated as max(v1, v2) / 2 rather than (v1 + v2) / 4. Where a pixel's
// estimate is carried by rare large samples (a luminaire chosen with probability 0.01 weighs 100
// times its share when it is), a render that has drawn few of them has a low mean and a low
// sample variance together, and the comparison would fail a correct implementation; the larger
// of two independent variance estimates is much less likely to be low. `plain_variance` receives
// the variance of the image mean from (v1 + v2) / 4, for variance ratios.
dl::Film pooled(const dl::Scene& scene, const EstimatorOptions& e, int spp, std::uint64_t seed,
                double* plain_variance = nullptr) {
  const dl::Film a = render(scene, e, spp / 2, seed), b = render(scene, e, spp / 2, seed + 7919);
  dl::Film f = a;
  double plain = 0;
  for (std::size_t p = 0; p < f.mean.size(); ++p) {
    f.mean[p] = 0.5f * (a.mean[p] + b.mean[p]);
    f.mean_variance[p] = 0.5f * glm::max(a.mean_variance[p], b.mean_variance[p]);
    const vec3 v = 0.25f * (a.mean_variance[p] + b.mean_variance[p]);
    plain += (double(v.x) + double(v.y) + double(v.z)) / 3.0;
  }
  if (plain_variance) *plain_variance = plain / (double(f.mean.size()) * double(f.mean.size()));
  return f;
}

// Parameters of the `fitted` strategy that are far from `estimate` (theta in kParameterNames'
// order: the six exponents, the sun's log-bias, the floor). The second pushes every exponent to
// where a luminaire whose features are small or zero at a point (its random point behind the
// tangent plane, its centre seen edge-on) keeps only floor / N_c, and its floor is the smallest
// allowed: the false-zero rule is all that keeps it unbiased.
struct FittedModel {
  const char* name;
  dl::AlphaModel model;
};
const FittedModel kFittedModels[] = {{"moderate", {{0.6, 0.4, -1.5, 0.8, 1.2, 0.5, 2.0, 0.02}}},
                                     {"extreme", {{3, -2, 4, 2, -3, 2, -5, dl::kMinFloor}}}};

EstimatorOptions fitted(EstimatorMode mode, const FittedModel& m) {
  EstimatorOptions e;
  e.mode = mode;
  e.alpha = AlphaStrategy::Fitted;
  e.model = m.model;
  return e;
}

std::string label(const EstimatorOptions& e) {
  std::ostringstream s;
  s << dl::to_string(e.mode);
  if (e.mode != EstimatorMode::PerLight) s << "/" << dl::to_string(e.alpha);
  if (e.mode != EstimatorMode::PerLight && e.alpha == AlphaStrategy::Fitted) {
    const auto m =
        std::find_if(std::begin(kFittedModels), std::end(kFittedModels),
                     [&](const FittedModel& f) { return f.model.theta == e.model.theta; });
    s << ":" << (m != std::end(kFittedModels) ? m->name : "custom");
  }
  if (!e.false_zero_guard) s << "/no-guard";
  s << "/K=" << e.shadow_rays;
  return s.str();
}

constexpr AlphaStrategy kAlphas[] = {AlphaStrategy::Uniform, AlphaStrategy::Power,
                                     AlphaStrategy::Estimate, AlphaStrategy::Center,
                                     AlphaStrategy::Tree};
constexpr int kAlphaCount = static_cast<int>(std::size(kAlphas));
constexpr EstimatorMode kUnionModes[] = {EstimatorMode::Union, EstimatorMode::SunPlusUnion};

// Samples per pixel. The comparisons rest on the normal approximation of a pixel's mean, which
// needs many samples wherever the estimate is carried by rare large ones: a luminaire chosen
// with probability alpha_floor / N_c (the guard's floor) contributes in about spp * 0.1 / N_c
// samples. Hence small images with many samples per pixel, more where the floor is all some
// luminaires get (sunroom's ceiling lights beside the sun, Figure 10's panel).
constexpr int kSpp = 1024;
constexpr int kReferenceSpp = 2048;

// --- Point estimates -----------------------------------------------------------------------

struct PointEstimate {
  dvec3 mean{0.0};
  dvec3 variance{0.0};  // of the mean
};

template <typename Sample>
PointEstimate point_estimate(int n, std::uint64_t seed, Sample sample) {
  dvec3 sum(0.0), sum2(0.0);
  for (int i = 0; i < n; ++i) {
    dl::Sampler rng = point_sampler(seed, i);
    const dvec3 v(sample(rng));
    sum += v;
    sum2 += v * v;
  }
  PointEstimate e;
  e.mean = sum / double(n);
  e.variance = (sum2 / double(n) - e.mean * e.mean) / double(n - 1);
  return e;
}

PointEstimate point_estimate(const dl::Scene& scene, const EstimatorOptions& o,
                             const dl::ShadingPoint& sp, int n, std::uint64_t seed) {
  const dl::DirectLighting direct(scene, o);
  std::uint64_t rays = 0;
  return point_estimate(n, seed, [&](dl::Sampler& rng) {
    const vec3 v = direct.estimate(sp, rng, rays);
    EXPECT_TRUE(finite(v));
    return v;
  });
}

// Luminaire i's own contribution f Le cos V / p at sp (Eq. 3), written from the public API only.
vec3 one_light(const dl::Scene& scene, std::size_t i, const dl::ShadingPoint& sp, glm::vec2 u) {
  const dl::LightSet& lights = scene.lights();
  if (!lights.can_contribute(i, sp.point, sp.normal)) return vec3(0.0f);
  const dl::LightSample s = lights.sample(i, sp.point, sp.normal, u);
  if (!(s.pdf > 0) || s.Le == vec3(0.0f)) return vec3(0.0f);
  const float cos_theta = glm::dot(sp.normal, s.wi);
  if (cos_theta <= 0) return vec3(0.0f);
  const dl::Ray r = std::isinf(s.distance)
                        ? dl::Scene::spawn(sp.point, sp.normal, s.wi)
                        : dl::Scene::spawn_to(sp.point, sp.normal, s.point, s.normal);
  if (scene.occluded(r)) return vec3(0.0f);
  return sp.bsdf->eval(sp.normal, s.wi, sp.wo) * s.Le * (cos_theta / s.pdf);
}

dltest::PhongPoint shading_point(const vec3& x, const vec3& n, const vec3& eye,
                                 const dl::Material& m) {
  return {x, glm::normalize(n), glm::normalize(eye - x), m};
}

// The fraction of a triangle's area strictly in front of the plane through x with unit normal n.
double area_fraction_in_front(const dl::TriangleLuminaire& t, const dvec3& x, const dvec3& n) {
  const dvec3 v[3] = {dvec3(t.p0), dvec3(t.p0 + t.e1), dvec3(t.p0 + t.e2)};
  std::vector<dvec3> clipped;  // Sutherland-Hodgman against the half-space
  for (int i = 0; i < 3; ++i) {
    const dvec3 &a = v[i], &b = v[(i + 1) % 3];
    const double da = glm::dot(a - x, n), db = glm::dot(b - x, n);
    if (da > 0) clipped.push_back(a);
    if ((da > 0) != (db > 0)) clipped.push_back(a + (b - a) * (da / (da - db)));
  }
  dvec3 area2(0.0);
  for (std::size_t i = 1; i + 1 < clipped.size(); ++i)
    area2 += glm::cross(clipped[i] - clipped[0], clipped[i + 1] - clipped[0]);
  return glm::length(area2) / glm::length(glm::cross(dvec3(t.e1), dvec3(t.e2)));
}

// --- 1. Every paper scene, every union configuration, against per-light --------------------

struct PaperScene {
  const char* file;
  glm::ivec2 resolution;
  int spp[5];              // of union, per alpha strategy (kAlphas' order)
  int sun_plus_union_spp;  // of sun+union (scenes with a sun)
  int reference_spp;       // of per-light
  bool per_light_k4;       // also per-light with K = 4 (once: it costs K N rays per sample)
  // `fitted`, on films of kFittedResolution:
  int fitted_reference_spp;  // of per-light
  int fitted_spp[2];         // of union and sun+union, per model (kFittedModels' order)
  bool center_is_biased;     // unguarded `center` fails the same comparisons at fitted_spp[0]
};

// `fitted` spreads the probability by features that know nothing of visibility, so a pixel's
// estimate is carried by rare samples more than with the guard's floor of 0.1: the fitted films
// are 5 x 4 pixels (each a probe pixel) with many samples each. The extreme parameters leave a
// luminaire whose features are small at a point (its random point near or behind the tangent
// plane, cubed) with 0.001 / N_c, and a sample of it then weighs 1000 N_c times its share: the
// pixel estimates are so heavy-tailed that their sample variances are unreliable below some
// 10^5 samples per pixel (cornell-box, whose lamp is two triangles: a pixel 6.3 sigma off at
// 32768 spp, and consistent at 262144), so for them only the image means are compared, which
// pool every pixel's samples. Over 32 seeds (DL_ESTIMATOR_TEST_SEED) the largest deviation of any
// fitted comparison was 3.9 sigma (bound 5.15), and unguarded `center` on sunroom was at least
// 28 sigma off.
constexpr glm::ivec2 kFittedResolution{5, 4};

// The samples go where a pixel's estimate is carried by rare samples:
//   cornell2, `center`: the tall box's front is a Figure 10 case (lamp_cool's centroid is behind
//     its plane, part of the lamp in front), so lamp_cool has only the floor there, 0.1 / 2;
//   cornell32, `uniform`: points that few of the 32 lamps reach (the short box's front at grazing
//     angles) draw a useful lamp in a few percent of their samples;
//   sunroom: with the sun in the union, `power`, `estimate` and `center` give it almost all the
//     probability where it can contribute (the 16 ceiling triangles share the floor), and
//     `uniform` gives the sun 1/17, which in a pixel that the thin sunlit stripe crosses is
//     seldom where it counts. sun+union samples the sun every time and has none of this.
const PaperScene kPaperScenes[] = {
    {"cornell2.json",
     {12, 12},
     {kSpp, kSpp, kSpp, 4 * kSpp, kSpp},
     0,
     kReferenceSpp,
     true,
     16 * kReferenceSpp,
     {16 * kSpp, 8 * kSpp},
     false},
    {"cornell32.json",
     {12, 12},
     {4 * kSpp, kSpp, kSpp, 2 * kSpp, kSpp},
     0,
     kReferenceSpp / 2,
     false,
     4 * kReferenceSpp,
     {8 * kSpp, 8 * kSpp},
     false},
    {"spheres.json",
     {12, 9},
     {kSpp, kSpp, kSpp, kSpp, kSpp},
     0,
     kReferenceSpp,
     false,
     8 * kReferenceSpp,
     {16 * kSpp, 8 * kSpp},
     false},
    // Sunroom's ceiling lights: where a triangle's centroid is behind a point's tangent plane,
    // unguarded `center` loses its light (a Figure 10 case).
    {"sunroom.json",
     {8, 6},
     {16 * kSpp, 4 * kSpp, 4 * kSpp, 4 * kSpp, 4 * kSpp},
     2 * kSpp,
     kReferenceSpp,
     false,
     4 * kReferenceSpp,
     {8 * kSpp, 8 * kSpp},
     true},
    {"cornell-box.json",
     {12, 12},
     {kSpp, kSpp, kSpp, kSpp, kSpp},
     0,
     kReferenceSpp,
     false,
     8 * kReferenceSpp,
     {16 * kSpp, 8 * kSpp},
     false}};

// How GoogleTest (and so CTest's test names) shows a parameter: the scene's file.
void PrintTo(const PaperScene& p, std::ostream* os) {
  *os << p.file;
}

class EstimatorAgreement : public ::testing::TestWithParam<PaperScene> {};

TEST_P(EstimatorAgreement, UnionAndSunPlusUnionMatchPerLight) {
  const PaperScene& param = GetParam();
  const dl::SceneDescription d = paper_scene(param.file, param.resolution);
  const dl::Scene scene(d);
  ASSERT_FALSE(scene.lights().empty());
  Agreement agree(kShareAgreementPerScene);
  const dl::Film reference = pooled(scene, kPerLight, param.reference_spp, 1);
  expect_finite(reference, "per-light");
  std::uint64_t seed = 100;
  for (int k = 0; k < kAlphaCount; ++k) {
    const EstimatorOptions u = estimator(EstimatorMode::Union, kAlphas[k]);
    const EstimatorOptions s = estimator(EstimatorMode::SunPlusUnion, kAlphas[k]);
    const dl::Film f = pooled(scene, u, param.spp[k], ++seed);
    expect_finite(f, label(u));
    agree.films(label(u) + " vs per-light", f, reference);
    if (d.sun) {
      const dl::Film g = pooled(scene, s, param.sun_plus_union_spp, ++seed);
      expect_finite(g, label(s));
      agree.films(label(s) + " vs per-light", g, reference);
    } else {
      // Without a sun, sun+union is the union, random number for random number: the same film
      // (at fewer samples, to save time), so the comparisons above hold for it too.
      const dl::Film a = render(scene, u, 64, seed), b = render(scene, s, 64, seed);
      EXPECT_TRUE(a.mean == b.mean && a.mean_variance == b.mean_variance)
          << label(s) << " differs from union on a scene without a sun";
    }
  }
  // K = 4 shadow rays: the union averages four samples of one alpha distribution.
  const EstimatorOptions union4 = estimator(EstimatorMode::Union, AlphaStrategy::Estimate, true, 4);
  const dl::Film f4 = pooled(scene, union4, param.spp[2], 200);
  expect_finite(f4, label(union4));
  agree.films(label(union4) + " vs per-light", f4, reference);
  if (param.per_light_k4) {  // K = 4 per luminaire
    EstimatorOptions per_light4 = kPerLight;
    per_light4.shadow_rays = 4;
    const dl::Film p4 = pooled(scene, per_light4, kSpp, 201);
    expect_finite(p4, label(per_light4));
    agree.films(label(per_light4) + " vs per-light/K=1", p4, reference);
  }
}

// The largest |a - b| / sigma over the comparisons Agreement::films makes: an estimator that
// these comparisons would flag has one above z_bound().
double largest_deviation(const dl::Film& a, const dl::Film& b) {
  double worst = 0;
  auto at = [&](const dvec3& x, const dvec3& vx, const dvec3& y, const dvec3& vy) {
    for (int c = 0; c < 3; ++c)
      if (vx[c] + vy[c] > 0)
        worst = std::max(worst, std::abs(x[c] - y[c]) / std::sqrt(vx[c] + vy[c]));
  };
  const ImageMean ma = image_mean(a), mb = image_mean(b);
  at(ma.mean, ma.variance, mb.mean, mb.variance);
  for (const glm::ivec2& q : probe_pixels(a.width, a.height)) {
    const std::size_t p = std::size_t(q.y) * a.width + q.x;
    at(dvec3(a.mean[p]), dvec3(a.mean_variance[p]), dvec3(b.mean[p]), dvec3(b.mean_variance[p]));
  }
  return worst;
}

// `fitted` keeps a floor of its own, so it is unbiased for any parameters: union and sun+union
// with two parameter sets far from the default agree with per-light.
TEST_P(EstimatorAgreement, FittedUnionAndSunPlusUnionMatchPerLight) {
  const PaperScene& param = GetParam();
  const dl::SceneDescription d = paper_scene(param.file, kFittedResolution);
  const dl::Scene scene(d);
  Agreement moderate(kShareFittedModerate), extreme(kShareFittedExtreme);
  const dl::Film reference = pooled(scene, kPerLight, param.fitted_reference_spp, 301);
  expect_finite(reference, "per-light");
  const ImageMean reference_mean = image_mean(reference);
  std::uint64_t seed = 310;
  for (int m = 0; m < 2; ++m) {
    const EstimatorOptions u = fitted(EstimatorMode::Union, kFittedModels[m]);
    const EstimatorOptions s = fitted(EstimatorMode::SunPlusUnion, kFittedModels[m]);
    auto compare = [&](const EstimatorOptions& e, const dl::Film& f) {
      expect_finite(f, label(e));
      if (m == 0) {
        moderate.films(label(e) + " vs per-light", f, reference);
      } else {
        const ImageMean mf = image_mean(f);
        extreme.check(label(e) + " vs per-light, image mean", mf.mean, mf.variance,
                      reference_mean.mean, reference_mean.variance);
      }
    };
    compare(u, pooled(scene, u, param.fitted_spp[m], ++seed));
    if (d.sun) {
      compare(s, pooled(scene, s, param.fitted_spp[m], ++seed));
    } else {
      const dl::Film a = render(scene, u, 16, seed), b = render(scene, s, 16, seed);
      EXPECT_TRUE(a.mean == b.mean && a.mean_variance == b.mean_variance)
          << label(s) << " differs from union on a scene without a sun";
    }
    // The false-zero guard and its floor are not `fitted`'s: turning them off changes nothing.
    EstimatorOptions off = u;
    off.false_zero_guard = false;
    off.alpha_floor = 0.5f;
    EXPECT_TRUE(render(scene, u, 4, seed).mean == render(scene, off, 4, seed).mean) << label(off);
  }
  if (param.center_is_biased) {
    const EstimatorOptions center = estimator(EstimatorMode::Union, AlphaStrategy::Center, false);
    const dl::Film biased = pooled(scene, center, param.fitted_spp[0], 320);
    const double worst = largest_deviation(biased, reference);
    std::printf("  %s vs per-light at %d spp: largest deviation %.1f sigma (bound %.2f)\n",
                label(center).c_str(), param.fitted_spp[0], worst, z_bound());
    EXPECT_GT(worst, 2 * z_bound()) << label(center) << " would pass: the comparisons are too weak";
    // (Its image mean alone is off by a few sigma only: the light is lost in a few pixels.)
  }
}

INSTANTIATE_TEST_SUITE_P(PaperScenes, EstimatorAgreement, ::testing::ValuesIn(kPaperScenes),
                         [](const ::testing::TestParamInfo<PaperScene>& p) {
                           std::string name = p.param.file;
                           name = name.substr(0, name.find('.'));
                           std::erase(name, '-');
                           return name;
                         });

// --- 2. Figure 10: a luminaire whose centre is behind the tangent plane ---------------------

// figure10.json: the partition z = -1 (facing the camera, +z) and lamp_straddle, a ceiling panel
// reaching over the partition's top, both of whose triangles have their centroids behind z = -1.
struct Figure10 {
  dl::SceneDescription description = paper_scene("figure10.json", {8, 8});
  dl::Scene scene{description};
  dl::Material white{"white", vec3(0.73f), vec3(0.0f), 0.0f};
  std::vector<std::size_t> straddle;  // lamp_straddle's triangles in the light set
  std::vector<std::size_t> front;     // lamp_front's

  Figure10() {
    for (std::size_t i = 0; i < scene.lights().size(); ++i) {
      const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[i]);
      (t.p0.z < -1.0f ? straddle : front).push_back(i);
    }
  }

  // A point on the partition 0.1 below its top, seen from the camera.
  dltest::PhongPoint partition_point(float x = 0.0f, float y = 1.5f) const {
    return shading_point({x, y, -1.0f}, {0, 0, 1}, description.camera.position, white);
  }

  // The pixels whose every corner's camera ray hits the partition's front.
  std::vector<bool> partition_pixels() const {
    const dl::Camera& c = description.camera;
    const dl::PinholeCamera camera(c);
    auto on_partition = [&](float px, float py) {
      const auto hit = scene.intersect({camera.origin(), camera.direction(px, py)});
      return hit && std::abs(hit->point.z + 1.0f) < 1e-4f && std::abs(hit->normal.z) > 0.99f;
    };
    std::vector<bool> mask(std::size_t(c.resolution.x) * c.resolution.y);
    for (int y = 0; y < c.resolution.y; ++y)
      for (int x = 0; x < c.resolution.x; ++x)
        mask[std::size_t(y) * c.resolution.x + x] =
            on_partition(float(x), float(y)) && on_partition(float(x + 1), float(y)) &&
            on_partition(float(x), float(y + 1)) && on_partition(float(x + 1), float(y + 1));
    return mask;
  }
};

// (a - b) / sqrt(va + vb) for the first channel (the scene is grey) and the mask's pixels.
double sigmas(const dl::Film& a, const dl::Film& b, const std::vector<bool>& mask = {}) {
  const ImageMean ma = image_mean(a, mask), mb = image_mean(b, mask);
  return (ma.mean.x - mb.mean.x) / std::sqrt(ma.variance.x + mb.variance.x);
}

TEST(Figure10, TheSceneHasTheFlaw) {
  const Figure10 f;
  ASSERT_EQ(f.straddle.size(), 2u);
  ASSERT_EQ(f.front.size(), 2u);
  const auto sp = f.partition_point();
  const dvec3 x(sp.point), n(sp.normal);
  for (std::size_t i : f.straddle) {
    const auto& t = std::get<dl::TriangleLuminaire>(f.scene.lights()[i]);
    const vec3 centroid = t.p0 + (t.e1 + t.e2) / 3.0f;
    EXPECT_LT(glm::dot(centroid - sp.point, sp.normal), 0.0f) << "centroid in front of the plane";
    EXPECT_TRUE(f.scene.lights().can_contribute(i, sp.point, sp.normal));
    const double fraction = area_fraction_in_front(t, x, n);
    EXPECT_GT(fraction, 0.05);
    EXPECT_LT(fraction, 0.95);
  }
  // Without the guard, the centre estimate gives the straddling panel nothing there.
  dl::DirectLighting center(f.scene, estimator(EstimatorMode::Union, AlphaStrategy::Center, false));
  std::vector<float> alpha(f.scene.lights().size());
  center.alphas(sp, alpha);
  for (std::size_t i : f.straddle) EXPECT_EQ(alpha[i], 0.0f);
  for (std::size_t i : f.front) EXPECT_GT(alpha[i], 0.0f);
}

TEST(Figure10, CenterWithoutTheGuardIsBiasedAndWithItIsNot) {
  const Figure10 f;
  Agreement agree(kShareFigure10Films);
  const dl::Film reference = pooled(f.scene, kPerLight, kReferenceSpp, 1);
  const std::vector<bool> partition = f.partition_pixels();
  const auto pixels = std::count(partition.begin(), partition.end(), true);
  ASSERT_GE(pixels, 10);
  // With the guard, the panel's triangles get the floor, 0.1 / 4 each, and only the part of a
  // sample in front of the partition counts (8 % of the first triangle): a useful sample of it
  // comes about once in 500 on the partition, so many samples for the normal approximation.
  constexpr int guarded_spp = 16 * kSpp;

  const EstimatorOptions center = estimator(EstimatorMode::Union, AlphaStrategy::Center, false);
  const dl::Film biased = pooled(f.scene, center, kSpp, 2);
  expect_finite(biased, label(center));
  const double image = sigmas(biased, reference), region = sigmas(biased, reference, partition);
  std::printf(
      "  center without the guard: image mean %.1f sigma, partition (%td pixels) %.1f sigma"
      " from per-light; partition mean %.4f vs %.4f\n",
      image, pixels, region, image_mean(biased, partition).mean.x,
      image_mean(reference, partition).mean.x);
  // Darker: the panel's light on the partition is lost. (Over the whole image the loss is
  // diluted by the rest of the room, which is unaffected: printed, not asserted.)
  EXPECT_LT(region, -6.0);

  const EstimatorOptions center_guard =
      estimator(EstimatorMode::Union, AlphaStrategy::Center, true);
  const dl::Film guarded = pooled(f.scene, center_guard, guarded_spp, 3);
  expect_finite(guarded, label(center_guard));
  agree.films(label(center_guard) + " vs per-light", guarded, reference);

  // The random-point estimate without the guard: zero whenever the point falls behind the
  // partition's plane, so the panel's light is lost with that probability (see the next test).
  // Its variance is unbounded too: when the point falls just in front of the plane, the estimate
  // and so alpha are positive but arbitrarily small, and a triangle chosen with probability alpha
  // weighs 1 / alpha (the tail of a sample's distribution falls off as 1 / x^2). Now and then a
  // render draws such a sample and its variance comes out several times larger: many samples,
  // so that the bias still stands out.
  const EstimatorOptions est = estimator(EstimatorMode::Union, AlphaStrategy::Estimate, false);
  const dl::Film est_biased = pooled(f.scene, est, 4 * kSpp, 4);
  expect_finite(est_biased, label(est));
  const double est_image = sigmas(est_biased, reference);
  const double est_region = sigmas(est_biased, reference, partition);
  std::printf("  estimate without the guard: image mean %.1f sigma, partition %.1f sigma\n",
              est_image, est_region);
  EXPECT_LT(est_region, -6.0);

  const EstimatorOptions est_guard = estimator(EstimatorMode::Union, AlphaStrategy::Estimate, true);
  const dl::Film est_guarded = pooled(f.scene, est_guard, guarded_spp, 5);
  agree.films(label(est_guard) + " vs per-light", est_guarded, reference);
}

// The point sp moved by at most 5e-5 within its tangent plane: the same point as far as these
// tests can tell, with a new hash. The estimate's point on each luminaire is a hash of the
// shading point (light_sampler.h), so its chance of a zero alpha shows over many points, not at
// one.
dl::ShadingPoint rehashed(dl::ShadingPoint sp, dl::Sampler& rng) {
  const vec3 t = glm::normalize(glm::cross(sp.normal, std::abs(sp.normal.x) < 0.9f ? vec3(1, 0, 0)
                                                                                   : vec3(0, 1, 0)));
  const vec3 b = glm::cross(sp.normal, t);
  const glm::vec2 u = rng.get2d() - 0.5f;
  sp.point += 1e-4f * (u.x * t + u.y * b);
  return sp;
}

// At a partition point the unguarded union's expectation is sum_i P(alpha_i > 0) I_i, with I_i
// luminaire i's contribution: the centre estimate drops the panel (P = 0), the random-point
// estimate keeps each of its triangles with the probability that a uniform point of it is in front
// of the partition's plane, its area fraction there. Both are checked against that prediction.
TEST(Figure10, UnguardedExpectationIsTheContributionsWeightedByTheChanceOfANonzeroAlpha) {
  const Figure10 f;
  Agreement agree(kShareFigure10Point);
  constexpr int n = 100000;
  const std::size_t count = f.scene.lights().size();
  for (const float y : {1.55f, 1.2f}) {
    const auto sp = f.partition_point(0.1f, y);
    const std::string at = "at y = " + std::to_string(y) + ": ";
    // Each luminaire's contribution on its own, and the prediction.
    PointEstimate total, kept_estimate, kept_center;
    std::vector<double> fraction(count);
    for (std::size_t i = 0; i < count; ++i) {
      const PointEstimate li = point_estimate(
          n, 10 + i, [&](dl::Sampler& rng) { return one_light(f.scene, i, sp, rng.get2d()); });
      const auto& t = std::get<dl::TriangleLuminaire>(f.scene.lights()[i]);
      fraction[i] = area_fraction_in_front(t, dvec3(sp.point), dvec3(sp.normal));
      const bool straddles = std::find(f.straddle.begin(), f.straddle.end(), i) != f.straddle.end();
      if (!straddles) {
        EXPECT_NEAR(fraction[i], 1.0, 1e-6);
      }
      total.mean += li.mean;
      total.variance += li.variance;
      kept_estimate.mean += fraction[i] * li.mean;
      kept_estimate.variance += fraction[i] * fraction[i] * li.variance;
      if (!straddles) {
        kept_center.mean += li.mean;
        kept_center.variance += li.variance;
      }
    }
    const PointEstimate per_light = point_estimate(f.scene, kPerLight, sp, n, 1);
    agree.check(at + "sum of the luminaires vs per-light", total.mean, total.variance,
                per_light.mean, per_light.variance);

    // The chance of a nonzero alpha is the area fraction in front (binomial counts).
    const dl::DirectLighting est(f.scene,
                                 estimator(EstimatorMode::Union, AlphaStrategy::Estimate, false));
    std::vector<double> nonzero(count, 0.0);
    std::vector<float> alpha(count);
    for (int k = 0; k < n; ++k) {
      dl::Sampler rng = point_sampler(3, k);
      est.alphas(rehashed(sp, rng), alpha);
      for (std::size_t i = 0; i < count; ++i) nonzero[i] += alpha[i] > 0.0f;
    }
    for (std::size_t i : f.straddle) {
      const double p = fraction[i];
      agree.check(at + "P(alpha > 0) of triangle " + std::to_string(i), nonzero[i] / n, 0.0, p,
                  p * (1 - p) / n);
    }

    std::uint64_t rays = 0;
    const PointEstimate e = point_estimate(n, 2, [&](dl::Sampler& rng) {
      const dl::ShadingPoint moved = rehashed(sp, rng);
      return est.estimate(moved, rng, rays);
    });
    const PointEstimate c = point_estimate(
        f.scene, estimator(EstimatorMode::Union, AlphaStrategy::Center, false), sp, n, 3);
    agree.check(at + "estimate without the guard vs sum_i P(alpha_i > 0) I_i", e.mean, e.variance,
                kept_estimate.mean, kept_estimate.variance);
    agree.check(at + "center without the guard vs lamp_front's contribution alone", c.mean,
                c.variance, kept_center.mean, kept_center.variance);
    const double bias_e =
        (e.mean.x - per_light.mean.x) / std::sqrt(e.variance.x + per_light.variance.x);
    const double bias_c =
        (c.mean.x - per_light.mean.x) / std::sqrt(c.variance.x + per_light.variance.x);
    std::printf(
        "  %sper-light %.4f, estimate %.4f (%.1f sigma, predicted %.4f), center %.4f (%.1f"
        " sigma, predicted %.4f)\n",
        at.c_str(), per_light.mean.x, e.mean.x, bias_e, kept_estimate.mean.x, c.mean.x, bias_c,
        kept_center.mean.x);
    EXPECT_LT(bias_e, -6.0);
    EXPECT_LT(bias_c, -6.0);

    // With the guard both are unbiased.
    for (AlphaStrategy a : {AlphaStrategy::Estimate, AlphaStrategy::Center}) {
      const PointEstimate g = point_estimate(f.scene, estimator(EstimatorMode::Union, a, true), sp,
                                             n, 4 + static_cast<int>(a));
      agree.check(at + std::string(dl::to_string(a)) + " with the guard vs per-light", g.mean,
                  g.variance, per_light.mean, per_light.variance);
    }
  }
}

// --- 3. sunroom: the sun on its own and inside the union -----------------------------------

TEST(SunPlusUnion, AgreesWithUnionAndTheSunInsideTheUnionWithPerLight) {
  const dl::Scene scene(paper_scene("sunroom.json", {8, 6}));
  Agreement agree(kShareSunroom);
  // In the union the sun takes almost all the probability (see kPaperScenes): many samples.
  const dl::Film u = pooled(scene, estimator(EstimatorMode::Union), 4 * kSpp, 1);
  const dl::Film s = pooled(scene, estimator(EstimatorMode::SunPlusUnion), 4 * kSpp, 2);
  agree.films("sun+union vs union", s, u);
  // The sun's rays: one, stratified with the jitter, and a set of 16 (the default is 4).
  for (const int rays : {1, 16}) {
    EstimatorOptions o = estimator(EstimatorMode::SunPlusUnion);
    o.sun_rays = rays;
    agree.films("sun+union with " + std::to_string(rays) + " sun rays vs union", pooled(scene, o, 4 * kSpp, 3), u);
  }

  // Floor points in the sunlit stripe (z ~ -0.66 ... -0.61) and one in the shade beside it.
  dl::Material floor{"floor", vec3(0.55f, 0.45f, 0.35f), vec3(0.0f), 0.0f};
  const vec3 eye = scene.camera().position;
  constexpr int n = 40000;
  for (const vec3& x :
       {vec3(0.0f, 0.0f, -0.635f), vec3(-0.6f, 0.0f, -0.64f), vec3(0.0f, 0.0f, -0.3f)}) {
    const auto sp = shading_point(x, {0, 1, 0}, eye, floor);
    const std::string at = "at (" + std::to_string(x.x) + ", 0, " + std::to_string(x.z) + "): ";
    const PointEstimate per_light = point_estimate(scene, kPerLight, sp, n, 1);
    std::printf("  %sper-light %.3f\n", at.c_str(), per_light.mean.x);
    for (EstimatorMode mode : kUnionModes)
      for (AlphaStrategy alpha : {AlphaStrategy::Power, AlphaStrategy::Estimate}) {
        const EstimatorOptions o = estimator(mode, alpha);
        const PointEstimate e = point_estimate(scene, o, sp, n, 7);
        agree.check(at + label(o) + " vs per-light", e.mean.x, e.variance.x, per_light.mean.x,
                    per_light.variance.x);
      }
    if (x.z < -0.5f)
      EXPECT_GT(per_light.mean.x, 10.0) << at << "expected to be in the sun";
    else
      EXPECT_LT(per_light.mean.x, 1.0) << at << "expected to be in the shade";
  }
}

// --- 4. Degenerate cases -------------------------------------------------------------------

// Every mode, alpha strategy and guard setting, and `fitted` with each of kFittedModels.
std::vector<EstimatorOptions> every_estimator() {
  std::vector<EstimatorOptions> all = {kPerLight};
  for (EstimatorMode mode : kUnionModes) {
    for (AlphaStrategy alpha : kAlphas)
      for (bool guard : {true, false}) all.push_back(estimator(mode, alpha, guard));
    for (const FittedModel& m : kFittedModels)
      all.push_back(fitted(mode, m));  // no guard to turn off
  }
  return all;
}

// A grey floor seen from straight above; `lamp_up` adds a 1 x 1 lamp at y = 1 facing up (away
// from the floor, towards the camera) and a sun below the horizon.
dl::SceneDescription floor_from_above(bool lamp_up) {
  dl::SceneDescription d;
  d.materials.push_back({"grey", vec3(0.5f), vec3(0.0f), 0.0f});
  d.materials.push_back({"black", vec3(0.0f), vec3(0.0f), 0.0f});
  d.meshes.push_back(dltest::quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0}));
  if (lamp_up) {
    dl::TriangleMesh lamp = dltest::quad({-0.5f, 1, -0.5f}, {0, 0, 1}, {1, 0, 0}, 1);  // z x x = +y
    lamp.emission.radiance = {10.0f, 5.0f, 2.0f};
    d.meshes.push_back(lamp);
    dl::Sun sun;
    sun.direction = glm::normalize(vec3(0.3f, -1.0f, 0.2f));
    sun.irradiance = vec3(1000.0f);
    d.sun = sun;
  }
  d.camera.position = {0, 3, 0};
  d.camera.look_at = {0, 0, 0};
  d.camera.up = {0, 0, -1};
  d.camera.fov_y = 60;
  d.camera.resolution = {16, 16};
  return d;
}

TEST(EstimatorDegenerate, NoLuminairesGiveABlackImage) {
  const dl::Scene scene(floor_from_above(false));
  ASSERT_TRUE(scene.lights().empty());
  const dl::Material grey{"grey", vec3(0.5f), vec3(0.0f), 0.0f};
  const auto sp = shading_point({0.5f, 0, 0.5f}, {0, 1, 0}, {0, 3, 0}, grey);
  for (const EstimatorOptions& e : every_estimator()) {
    const dl::Film f = render(scene, e, 4, 1);
    std::size_t nonzero = 0;
    for (std::size_t p = 0; p < f.mean.size(); ++p)
      nonzero += f.mean[p] != vec3(0.0f) || f.mean_variance[p] != vec3(0.0f);
    EXPECT_EQ(nonzero, 0u) << label(e);
    const dl::DirectLighting direct(scene, e);
    dl::Sampler rng(dl::Rng(1, 1));
    std::uint64_t rays = 0;
    EXPECT_EQ(direct.estimate(sp, rng, rays), vec3(0.0f)) << label(e);
    EXPECT_EQ(rays, 0u) << label(e);
    direct.alphas(sp, std::span<float>());  // nothing to fill; must not touch anything
  }
}

// The lamp faces away from the floor and the sun is below the floor's horizon: nothing can light
// anything the camera sees. Every sample is 0 (floor) or the lamp's radiance (lamp seen directly),
// so a pixel is Le times the fraction of its samples that hit the lamp.
TEST(EstimatorDegenerate, LuminairesThatCannotContributeGiveZero) {
  const dl::SceneDescription d = floor_from_above(true);
  const dl::Scene scene(d);
  ASSERT_EQ(scene.lights().size(), 3u);  // two triangles and the sun
  const vec3 le = d.meshes.back().emission.radiance;
  constexpr int spp = 16;
  for (const EstimatorOptions& e : every_estimator()) {
    dl::RenderStats stats;
    dl::RenderOptions o;
    o.spp = spp;
    o.seed = 3;
    o.threads = 2;
    o.estimator = e;
    const dl::Film f = dl::render(scene, o, &stats);
    EXPECT_EQ(stats.shadow_rays, 0u) << label(e) << ": no luminaire can contribute, no ray to cast";
    int zero = 0, full = 0;
    for (std::size_t p = 0; p < f.mean.size(); ++p) {
      const vec3 m = f.mean[p];
      ASSERT_TRUE(finite(m)) << label(e);
      const double hits = double(m.x) / double(le.x) * spp;
      EXPECT_NEAR(hits, std::round(hits), 1e-3) << label(e) << ", pixel " << p << ": " << m.x;
      EXPECT_NEAR(m.y, le.y * (m.x / le.x), 1e-5f * le.y) << label(e) << ", pixel " << p;
      EXPECT_NEAR(m.z, le.z * (m.x / le.x), 1e-5f * le.z) << label(e) << ", pixel " << p;
      zero += m == vec3(0.0f);
      full += m == le;
    }
    EXPECT_GT(zero, 100) << label(e);  // the floor around the lamp
    EXPECT_GT(full, 4) << label(e);    // the lamp's middle
    EXPECT_EQ(f.at(0, 0), vec3(0.0f)) << label(e);
    EXPECT_EQ(f.at(8, 8), le) << label(e);
  }
  // The same at a floor point under the lamp, and the alphas are all 0.
  const dl::Material grey{"grey", vec3(0.5f), vec3(0.0f), 0.0f};
  const auto sp = shading_point({0.1f, 0, 0.2f}, {0, 1, 0}, {0, 3, 0}, grey);
  for (const EstimatorOptions& e : every_estimator()) {
    const dl::DirectLighting direct(scene, e);
    std::vector<float> alpha(scene.lights().size(), -1.0f);
    std::uint64_t rays = 0;
    for (int k = 0; k < 16; ++k) {
      dl::Sampler rng(dl::Rng(5, k));
      EXPECT_EQ(direct.estimate(sp, rng, rays), vec3(0.0f)) << label(e);
      // Only the table strategies know at once that nothing can contribute; the O(1) ones choose
      // a luminaire that then gives 0 without a ray.
      if (e.mode == EstimatorMode::PerLight || e.alpha == AlphaStrategy::Uniform ||
          e.alpha == AlphaStrategy::Power)
        continue;
      direct.alphas(sp, alpha);
      for (float a : alpha) EXPECT_EQ(a, 0.0f) << label(e);
    }
  }
}

TEST(EstimatorDegenerate, ZeroEmissionMakesNoLuminaire) {
  // A scene file with a zero-emission quad and sphere beside an emitting quad.
  const fs::path file = fs::temp_directory_path() / "dl_estimator_test_zero_emission.json";
  {
    std::ofstream out(file);
    out << R"({"directlight": 1, "camera": {"position": [0, 1, 3], "look_at": [0, 0, 0],
      "resolution": [8, 8]},
      "shapes": [
        {"type": "quad", "name": "floor", "corner": [-2, 0, -2], "edge1": [0, 0, 4],
         "edge2": [4, 0, 0]},
        {"type": "quad", "name": "dark", "corner": [-0.5, 1, -0.5], "edge1": [1, 0, 0],
         "edge2": [0, 0, 1], "emission": [0, 0, 0]},
        {"type": "sphere", "name": "dark_ball", "center": [1, 0.5, 0], "radius": 0.2,
         "emission": [0, 0, 0]},
        {"type": "quad", "name": "lit", "corner": [-0.5, 1.5, -0.5], "edge1": [1, 0, 0],
         "edge2": [0, 0, 1], "emission": [1, 1, 1]}]})";
  }
  const dl::Scene file_scene(dl::load_scene(file));
  fs::remove(file);
  EXPECT_EQ(file_scene.lights().size(), 2u);  // the lit quad's two triangles only

  // cornell2 with lamp_warm animated to emission 0 at frame 2.
  dl::SceneDescription d = paper_scene("cornell2.json", {12, 12});
  dl::Track track;
  track.target = dl::Track::Target::ShapeEmission;
  track.shape = "lamp_warm";
  track.frames = {1.0, 2.0};
  track.values = {vec3(15, 12, 8), vec3(0.0f)};
  d.animation.emplace();
  d.animation->last_frame = 2;
  d.animation->tracks = {track};
  EXPECT_EQ(dl::Scene(dl::at_frame(d, 1.5)).lights().size(), 2u);
  const dl::Scene dark(dl::at_frame(d, 2.0));
  ASSERT_EQ(dark.lights().size(), 1u);
  Agreement agree(kShareZeroEmission);
  const dl::Film reference = pooled(dark, kPerLight, kReferenceSpp, 1);
  const dl::Film f = pooled(dark, estimator(EstimatorMode::Union, AlphaStrategy::Power), kSpp, 2);
  expect_finite(reference, "per-light at frame 2");
  expect_finite(f, "union at frame 2");
  agree.films("union/power at frame 2 vs per-light", f, reference);

  // sunroom with the sun animated to irradiance 0: no sun, so sun+union is the union exactly.
  dl::SceneDescription s = paper_scene("sunroom.json", {16, 12});
  dl::Track sun;
  sun.target = dl::Track::Target::SunIrradiance;
  sun.frames = {1.0, 2.0};
  sun.values = {vec3(1000, 950, 900), vec3(0.0f)};
  s.animation.emplace();
  s.animation->last_frame = 2;
  s.animation->tracks = {sun};
  const dl::Scene no_sun(dl::at_frame(s, 2.0));
  EXPECT_EQ(no_sun.lights().size(), 16u);  // eight quads, two triangles each
  for (AlphaStrategy alpha : kAlphas) {
    const dl::Film a = render(no_sun, estimator(EstimatorMode::Union, alpha), 8, 4);
    const dl::Film b = render(no_sun, estimator(EstimatorMode::SunPlusUnion, alpha), 8, 4);
    expect_finite(a, "sunroom without its sun");
    EXPECT_TRUE(a.mean == b.mean) << dl::to_string(alpha);
  }
}

// Shading points on luminaires: finite, non-negative, and right where the answer is known.
TEST(EstimatorDegenerate, ShadingPointOnALuminaire) {
  Agreement agree(kShareOnALuminaire);
  // cornell2's lamps are coplanar (y = 1.98): from a point on one, no luminaire is strictly above
  // the tangent plane on either side, so the estimate is exactly 0.
  {
    const dl::Scene scene(paper_scene("cornell2.json", {8, 8}));
    const dl::Material white{"white", vec3(0.73f), vec3(0.0f), 0.0f};
    const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[0]);
    for (const vec3& x : {t.p0 + (t.e1 + t.e2) / 3.0f, t.p0, t.p0 + 0.5f * t.e1}) {
      for (const vec3& n : {t.normal, -t.normal}) {
        const auto sp = shading_point(x, n, x + n + vec3(0.1f, 0, 0.2f), white);
        for (const EstimatorOptions& e : every_estimator()) {
          const dl::DirectLighting direct(scene, e);
          std::uint64_t rays = 0;
          for (int k = 0; k < 64; ++k) {
            dl::Sampler rng(dl::Rng(9, k));
            EXPECT_EQ(direct.estimate(sp, rng, rays), vec3(0.0f)) << label(e);
          }
        }
      }
    }
  }
  // A tilted two-sided triangle lamp beside a sphere lamp, above a floor: points on each lamp (the
  // centroid exactly, vertices, random points), on both sides. Any result must be finite.
  {
    dl::SceneDescription d;
    d.materials.push_back({"grey", vec3(0.5f), vec3(0.5f), 10.0f});
    d.meshes.push_back(dltest::quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0}));
    dl::TriangleMesh lamp;
    lamp.positions = {{-0.7f, 0.8f, 0.1f}, {0.3f, 1.4f, -0.6f}, {0.1f, 0.6f, 0.9f}};
    lamp.indices = {{0, 1, 2}};
    lamp.material = 0;
    lamp.emission.radiance = vec3(4.0f);
    lamp.emission.two_sided = true;
    lamp.emission.exponent = 2.0f;
    d.meshes.push_back(lamp);
    dl::Sphere ball;
    ball.center = {0.9f, 0.7f, 0.2f};
    ball.radius = 0.25f;
    ball.emission.radiance = vec3(3.0f);
    ball.material = 0;
    d.spheres.push_back(ball);
    const dl::Scene scene(d);
    ASSERT_EQ(scene.lights().size(), 2u);
    const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[0]);
    const auto& s = std::get<dl::SphereLuminaire>(scene.lights()[1]);
    // (point, normal): the centroid exactly, a vertex and an edge, the sphere's top and side.
    std::vector<std::pair<vec3, vec3>> points = {
        {t.p0 + (t.e1 + t.e2) / 3.0f, t.normal},
        {t.p0 + (t.e1 + t.e2) / 3.0f, -t.normal},
        {t.p0 + t.e1, t.normal},
        {t.p0 + 0.5f * t.e2, -t.normal},
        {s.center + s.radius * vec3(0, 1, 0), vec3(0, 1, 0)},
        {s.center + s.radius * vec3(-1, 0, 0), vec3(-1, 0, 0)}};
    dl::Rng pick(4, 4);
    for (int k = 0; k < 6; ++k) {
      glm::vec2 u = pick.uniform2();
      if (u.x + u.y > 1) u = 1.0f - u;
      points.push_back({t.p0 + u.x * t.e1 + u.y * t.e2, k % 2 ? t.normal : -t.normal});
    }
    const dl::Material& grey = d.materials[0];
    const vec3 eye(0.2f, 3.0f, 2.5f);
    for (const auto& [x, n] : points)
      for (const EstimatorOptions& e : every_estimator()) {
        const dl::DirectLighting direct(scene, e);
        const auto sp = shading_point(x, n, eye, grey);
        std::uint64_t rays = 0;
        for (int k = 0; k < 64; ++k) {
          dl::Sampler rng(dl::Rng(11, k));
          const vec3 v = direct.estimate(sp, rng, rays);
          EXPECT_TRUE(finite(v) && v.x >= 0 && v.y >= 0 && v.z >= 0)
              << label(e) << " at (" << x.x << ", " << x.y << ", " << x.z << "): " << v.x;
        }
      }
    // On the sphere's top the triangle lamp is above the horizon: union and per-light agree.
    // (Nothing of the sphere itself is above its own tangent plane.)
    const auto top = shading_point(points[4].first, points[4].second, eye, grey);
    constexpr int n = 40000;
    const PointEstimate per_light = point_estimate(scene, kPerLight, top, n, 1);
    EXPECT_GT(per_light.mean.x, 0.0);
    for (AlphaStrategy a : kAlphas) {
      const PointEstimate u = point_estimate(scene, estimator(EstimatorMode::Union, a), top, n, 2);
      agree.check("on the sphere's top, union/" + std::string(dl::to_string(a)) + " vs per-light",
                  u.mean, u.variance, per_light.mean, per_light.variance);
    }
  }
}

TEST(AlphaDistribution, SumToOneAndRespectTheGuard) {
  // What each strategy promises (light_sampler.h): the table strategies (estimate, center) give
  // 0 exactly to the luminaires that cannot contribute and at least floor / N_c to those that
  // can; uniform and power are O(1) and give every luminaire of the union its share wherever it
  // is; the tree gives every luminaire that can contribute a positive share. All of them sum to
  // 1 wherever some luminaire can contribute. Unguarded, the tree's clusters are the estimate's.
  const dl::Material white{"white", vec3(0.73f), vec3(0.2f), 20.0f};
  for (const char* file : {"cornell32.json", "sunroom.json", "spheres.json", "figure10.json"}) {
    const dl::Scene scene(paper_scene(file, {16, 12}));
    const dl::LightSet& lights = scene.lights();
    const auto points = surface_points(scene, 1);
    ASSERT_GT(points.size(), 100u);
    std::vector<float> alpha(lights.size());
    int none = 0;  // points where no luminaire can contribute
    for (EstimatorMode mode : kUnionModes)
      for (AlphaStrategy strategy : kAlphas)
        for (const float floor : {0.0f, 0.1f, 0.5f, 1.0f}) {  // 0: the guard off
          EstimatorOptions o = estimator(mode, strategy, floor > 0);
          if (floor > 0) o.alpha_floor = floor;
          const dl::DirectLighting direct(scene, o);
          const std::string what =
              std::string(file) + ", " + label(o) + ", floor " + std::to_string(floor);
          const bool table = strategy == AlphaStrategy::Estimate || strategy == AlphaStrategy::Center;
          auto in_union = [&](std::size_t i) {
            return !(std::holds_alternative<dl::SunLuminaire>(lights[i]) &&
                     mode == EstimatorMode::SunPlusUnion);
          };
          int members = 0;
          for (std::size_t i = 0; i < lights.size(); ++i) members += in_union(i);
          for (std::size_t k = 0; k < points.size(); ++k) {
            const auto& [x, n] = points[k];
            const auto sp = shading_point(x, n, x + n, white);
            direct.alphas(sp, alpha);
            int contributing = 0;
            double sum = 0;
            for (std::size_t i = 0; i < lights.size(); ++i) {
              const bool can = lights.can_contribute(i, x, n) && in_union(i);
              contributing += can;
              sum += double(alpha[i]);
              ASSERT_TRUE(std::isfinite(alpha[i]) && alpha[i] >= 0.0f && alpha[i] <= 1.0f)
                  << what << ": alpha " << alpha[i];
              if (!in_union(i) || (table && !can)) {
                ASSERT_EQ(alpha[i], 0.0f) << what << ": luminaire " << i << " cannot contribute";
              }
              // Unguarded, the estimate (the tree's clusters use it too) may miss a luminaire.
              if (can && (floor > 0 || !(table || strategy == AlphaStrategy::Tree))) {
                ASSERT_GT(alpha[i], 0.0f) << what << ": luminaire " << i << " can contribute";
              }
            }
            if (table && floor > 0) {
              const float share = o.alpha_floor / static_cast<float>(std::max(contributing, 1));
              for (std::size_t i = 0; i < lights.size(); ++i)
                if (lights.can_contribute(i, x, n) && in_union(i)) {
                  ASSERT_GE(alpha[i], share) << what << ": luminaire " << i << " below the floor";
                }
            }
            if (strategy == AlphaStrategy::Uniform)
              for (std::size_t i = 0; i < lights.size(); ++i)
                if (in_union(i)) {
                  ASSERT_NEAR(alpha[i], 1.0 / members, 1e-6) << what;
                }
            if (strategy == AlphaStrategy::Power && floor > 0)
              for (std::size_t i = 0; i < lights.size(); ++i)
                if (in_union(i)) {
                  ASSERT_GE(alpha[i], 0.999f * o.alpha_floor / members) << what;
                }
            if (contributing == 0) {
              ++none;
              if (table) {
                ASSERT_EQ(sum, 0.0) << what;
              }
              if (strategy == AlphaStrategy::Uniform || strategy == AlphaStrategy::Power) {
                ASSERT_NEAR(sum, 1.0, 1e-5) << what;
              }
            } else if (floor == 0 && strategy == AlphaStrategy::Tree) {
              // Unguarded, a cluster whose luminaires are all estimated 0 loses its share.
              ASSERT_LE(sum, 1.0 + 1e-5) << what;
            } else if (floor > 0 || sum > 0) {
              // Unguarded, everything may be estimated 0; otherwise the alphas are a distribution.
              ASSERT_NEAR(sum, 1.0, 1e-5) << what;
            }
          }
        }
    EXPECT_GT(none, 0) << file << ": no point without a luminaire in front: a case not covered";
  }
}

// --- 5 and 6. Variance ---------------------------------------------------------------------

// cornell32 seen from the usual place but looking lower, at (0, 0.5, 0), so that no luminaire is
// in the picture: a pixel that sees a lamp of radiance up to 100 over part of its area has a
// camera-jitter variance that dwarfs the direct lighting's and is the same for every estimator.
dl::SceneDescription cornell32_without_lamps_in_view(glm::ivec2 resolution) {
  dl::SceneDescription d = paper_scene("cornell32.json", resolution);
  d.camera.look_at = {0.0f, 0.5f, 0.0f};
  return d;
}

TEST(EstimatorVariance, FourShadowRaysBeatOneAndEstimatedAlphaBeatsUniform) {
  const dl::Scene scene(cornell32_without_lamps_in_view({16, 16}));
  // Every lamp vertex projects above the image's top edge (all are in front of the camera).
  const dl::Camera& c = scene.camera();
  const dl::PinholeCamera camera(c);
  const vec3 forward = camera.forward(), up = camera.up();
  for (std::size_t i = 0; i < scene.lights().size(); ++i) {
    const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[i]);
    for (const vec3& v : {t.p0, t.p0 + t.e1, t.p0 + t.e2}) {
      const vec3 d = v - c.position;
      ASSERT_GT(glm::dot(d, forward), 0.0f);
      EXPECT_GT(glm::dot(d, up) / glm::dot(d, forward), std::tan(glm::radians(0.5f * c.fov_y)));
    }
  }
  Agreement agree(kShareVariance);
  double v1 = 0, v4 = 0, vu = 0;
  const dl::Film k1 = pooled(scene, estimator(EstimatorMode::Union), kSpp, 1, &v1);
  const dl::Film k4 = pooled(
      scene, estimator(EstimatorMode::Union, AlphaStrategy::Estimate, true, 4), kSpp, 2, &v4);
  const dl::Film uniform =
      pooled(scene, estimator(EstimatorMode::Union, AlphaStrategy::Uniform), kSpp, 3, &vu);
  // The image means agree (their pixels are compared in EstimatorAgreement, with more samples
  // where `uniform` needs them).
  const ImageMean m1 = image_mean(k1), m4 = image_mean(k4), mu = image_mean(uniform);
  agree.check("union/estimate K=4 vs K=1, image mean", m4.mean, m4.variance, m1.mean, m1.variance);
  agree.check("union/uniform vs union/estimate, image mean", mu.mean, mu.variance, m1.mean,
              m1.variance);
  std::printf(
      "  cornell32 (%dx%d, no lamp in view) at %d spp, variance of the image mean: K=1 %.3g,"
      " K=4 %.3g (K=4/K=1 %.3f); uniform %.3g (uniform/estimate %.2f)\n",
      c.resolution.x, c.resolution.y, kSpp, v1, v4, v4 / v1, vu, vu / v1);
  EXPECT_LT(v4, 0.6 * v1);  // measured 0.51 (0.506-0.518 over 29 seeds)
  EXPECT_GT(vu, 7.0 * v1);  // measured 13.9 (13.3-14.6 over 29 seeds)
}

// --- The estimate in two steps (DirectLighting::shadow_rays, what the batched render loop uses)

// f(direct, mis) for every mode, K = 1 and 3, MIS off and on (the tree's alpha).
template <typename F>
void for_each_two_step_config(const dl::Scene& scene, F&& f) {
  for (EstimatorMode mode : {EstimatorMode::PerLight, EstimatorMode::Union, EstimatorMode::SunPlusUnion})
    for (int k : {1, 3, 64, 65})  // 64: a chunk of one point; 65: beyond the batched choices
      for (bool mis : {false, true}) {
        dl::EstimatorOptions options = estimator(mode, AlphaStrategy::Tree, true, k);
        options.mis = mis;
        f(dl::DirectLighting(scene, options), mis);
      }
}

// Whether p lies on the area luminaire l, to within 1e-3 of the scene's unit (a shadow ray's end
// is the sampled point pushed off the surface by a few ulps).
bool ends_on(const dl::LuminaireShape& l, const vec3& p) {
  constexpr float eps = 1e-3f;
  if (const auto* s = std::get_if<dl::SphereLuminaire>(&l))
    return std::abs(glm::length(p - s->center) - s->radius) < eps;
  const auto& t = std::get<dl::TriangleLuminaire>(l);
  const vec3 d = p - t.p0;
  if (std::abs(glm::dot(d, t.normal)) > eps) return false;
  // Barycentric coordinates of p's projection on the plane.
  const float e11 = glm::dot(t.e1, t.e1), e12 = glm::dot(t.e1, t.e2), e22 = glm::dot(t.e2, t.e2);
  const float d1 = glm::dot(d, t.e1), d2 = glm::dot(d, t.e2), det = e11 * e22 - e12 * e12;
  const float b1 = (e22 * d1 - e12 * d2) / det, b2 = (e11 * d2 - e12 * d1) / det;
  return b1 > -eps && b2 > -eps && b1 + b2 < 1.0f + eps;
}

// The shadow rays' values, summed where nothing blocks them, are the estimate itself, float for
// float, and the samplers are left at the same dimension: in every mode, with K = 1 and 3, on
// scenes with and without a sun and with spheres. Each ray names the luminaire it aims at.
TEST(ShadowRays, AreTheEstimateInTwoSteps) {
  for (const char* file : {"cornell2.json", "spheres.json", "sunroom.json"}) {
    const dl::Scene scene(paper_scene(file, {6, 5}));
    const auto points = surface_points(scene, 2);
    dl::Material m;  // glossy, so that MIS draws BSDF samples
    m.specular = glm::vec3(0.3f);
    m.exponent = 20.0f;
    for_each_two_step_config(scene, [&](const dl::DirectLighting& direct, bool mis) {
      std::vector<dl::ShadowRay> queries;
      int nonzero = 0;
      for (std::size_t p = 0; p < points.size(); ++p) {
        const dltest::PhongPoint sp(points[p].first, points[p].second, points[p].second, m);
        dl::Sampler a(dl::SamplerType::Sobol, 4), b(dl::SamplerType::Sobol, 4);
        a.start_pixel_sample(p, 1);
        b.start_pixel_sample(p, 1);
        std::uint64_t rays = 0;
        const vec3 one = direct.estimate(sp, a, rays);
        queries.clear();
        std::uint64_t traced = 0;
        const vec3 resolved = direct.shadow_rays(sp, b, queries, traced);
        vec3 two(0.0f);
        for (const dl::ShadowRay& q : queries) {
          if (scene.occluded(q.ray)) continue;
          two += q.value;
          // Each ray names its luminaire: the sun's runs to infinity, another's ends on the
          // luminaire it names.
          ASSERT_LT(q.light, scene.lights().size());
          const dl::LuminaireShape& named = scene.lights()[q.light];
          if (std::holds_alternative<dl::SunLuminaire>(named)) {
            EXPECT_TRUE(std::isinf(q.ray.tmax));
          } else {
            EXPECT_TRUE(ends_on(named, q.ray.origin + q.ray.direction))
                << file << ", " << label(direct.options()) << ", light " << q.light;
          }
        }
        two += resolved;
        ASSERT_EQ(one, two) << file << ", " << label(direct.options()) << ", mis " << mis
                            << ", point " << p;
        EXPECT_EQ(rays, queries.size() + traced);
        if (!mis) {
          EXPECT_EQ(traced, 0u);
        }
        EXPECT_EQ(a.get1d(), b.get1d()) << "the two ways draw different numbers";
        nonzero += one != vec3(0.0f);
      }
      EXPECT_GT(nonzero, 0) << file << ", " << label(direct.options());
    });
  }
}

// A diffuse reflection that varies with direction (brighter at grazing wi), with a bound and no
// lobe: per-light's Lambertian path, but evaluated ray by ray (it has no constant()).
class Sheen final : public dl::Bsdf {
 public:
  vec3 eval(const vec3& n, const vec3& wi, const vec3&) const override {
    return vec3(0.2f, 0.3f, 0.1f) * (1.5f - glm::dot(n, wi));
  }
  std::optional<dl::ReflectionBound> bound() const override { return dl::ReflectionBound{0.7f, 0.0f, 0.0f}; }
};

// Many points at once (the render loop's call) are each point's own estimate in two steps: per
// point, its rays in the same order with the same values and luminaires, the same returned
// value, and its sampler left at the same dimension. Over 70 points (a chunk of 64 and a rest),
// Lambertian (constant and varying) and glossy ones mixed, on scenes of triangles, spheres and a
// sun, in every mode.
TEST(ShadowRays, OfManyPointsAreEachPointsOwn) {
  for (const char* file : {"cornell2.json", "spheres.json", "sunroom.json"}) {
    const dl::Scene scene(paper_scene(file, {8, 6}));
    const auto where = surface_points(scene, 3);
    ASSERT_GE(where.size(), 70u);
    const dl::Material lambert_material;
    dl::Material glossy_material;
    glossy_material.specular = glm::vec3(0.3f);
    glossy_material.exponent = 20.0f;
    std::vector<std::unique_ptr<dltest::PhongPoint>> phong;
    std::vector<dl::ShadingPoint> points;
    const Sheen sheen;
    for (std::size_t p = 0; p < 70; ++p) {
      if (p % 3 == 0) {  // no Bsdf: Lambertian of albedo 1, or now and then a varying diffuse one
        points.push_back(dl::ShadingPoint{where[p].first, where[p].second, where[p].second,
                                          p % 9 == 3 ? &sheen : nullptr});
        continue;
      }
      const dl::Material& m = p % 3 == 2 ? glossy_material : lambert_material;  // outlive the points
      phong.push_back(std::make_unique<dltest::PhongPoint>(where[p].first, where[p].second, where[p].second, m));
      points.push_back(*phong.back());
    }
    for_each_two_step_config(scene, [&](const dl::DirectLighting& direct, bool) {
      std::vector<dl::Sampler> batch(points.size(), dl::Sampler(dl::SamplerType::Sobol, 9));
      std::vector<dl::Sampler*> samplers;
      // Four points a pixel (whose dimensions share their seeds), every other pixel's points
      // with the jitter that per-light's Lambertian points pair their numbers with.
      const auto start = [](dl::Sampler& s, std::size_t p) {
        s.start_pixel_sample(p / 4, static_cast<std::uint32_t>(p % 4 + 2));
        if (p / 4 % 2 == 0) s.get2d_paired_first();
      };
      for (std::size_t p = 0; p < points.size(); ++p) {
        start(batch[p], p);
        samplers.push_back(&batch[p]);
      }
      std::vector<dl::ShadowRay> all;
      std::vector<std::uint32_t> owners;
      std::vector<vec3> resolved(points.size(), vec3(0.0f));
      std::uint64_t traced_all = 0, traced_one = 0;
      direct.shadow_rays(points, samplers, all, owners, resolved, traced_all);
      ASSERT_EQ(all.size(), owners.size());
      std::size_t rays = 0;
      for (std::size_t p = 0; p < points.size(); ++p) {
        dl::Sampler one(dl::SamplerType::Sobol, 9);
        start(one, p);
        std::vector<dl::ShadowRay> own;
        const vec3 value = direct.shadow_rays(points[p], one, own, traced_one);
        std::vector<const dl::ShadowRay*> mine;
        for (std::size_t q = 0; q < all.size(); ++q)
          if (owners[q] == p) mine.push_back(&all[q]);
        ASSERT_EQ(mine.size(), own.size()) << file << ", " << label(direct.options()) << ", point " << p;
        for (std::size_t q = 0; q < own.size(); ++q) {
          EXPECT_EQ(mine[q]->value, own[q].value) << file << ", point " << p << ", ray " << q;
          EXPECT_EQ(mine[q]->light, own[q].light);
          EXPECT_EQ(mine[q]->ray.origin, own[q].ray.origin);
          EXPECT_EQ(mine[q]->ray.direction, own[q].ray.direction);
          EXPECT_EQ(mine[q]->ray.tmax, own[q].ray.tmax);
        }
        EXPECT_EQ(resolved[p], value) << file << ", " << label(direct.options()) << ", point " << p;
        EXPECT_EQ(batch[p].get1d(), one.get1d()) << "point " << p << " drew other numbers";
        rays += own.size();
      }
      EXPECT_EQ(rays, all.size());
      EXPECT_EQ(traced_all, traced_one);
      EXPECT_GT(rays, 0u) << file << ", " << label(direct.options());
    });
  }
}

// The sun's rays, taken four at a time in SIMD lanes where there is no MIS, are shadow_ray's
// scalar steps to the bit: the LightSet's sample for each number of the set, f Le cos / p weighed
// 1 / S, and Scene::spawn's ray; at Lambertian points with the library's Bsdf, without one, and
// with one that varies (evaluated lane by lane).
TEST(ShadowRays, SunRaysInLanesAreTheScalarSteps) {
  const dl::Scene scene(paper_scene("sunroom.json", {8, 6}));
  const auto where = surface_points(scene, 5);
  constexpr int kRays = 8;
  dl::EstimatorOptions options = estimator(EstimatorMode::SunPlusUnion, AlphaStrategy::Tree, true, 1);
  options.sun_rays = kRays;
  const dl::DirectLighting direct(scene, options);
  const dl::LightSet& lights = direct.lights();
  std::uint32_t sun = 0;
  while (!std::holds_alternative<dl::SunLuminaire>(lights[sun])) ++sun;
  const dl::Material lambert;
  const dl::PhongBsdf phong(lambert);
  const Sheen sheen;
  int compared = 0;
  for (std::size_t p = 0; p < where.size(); ++p) {
    const dl::Bsdf* bsdf = p % 3 == 0 ? nullptr : p % 3 == 1 ? static_cast<const dl::Bsdf*>(&phong) : &sheen;
    const dl::ShadingPoint sp{where[p].first, where[p].second, where[p].second, bsdf};
    dl::Sampler sampler(dl::SamplerType::Sobol, 3);
    sampler.start_pixel_sample(p, 1);
    dl::Sampler copy = sampler;
    std::vector<dl::ShadowRay> rays;
    std::uint64_t traced = 0;
    direct.shadow_rays(sp, sampler, rays, traced);
    std::vector<dl::ShadowRay> sun_rays;
    for (const dl::ShadowRay& q : rays)
      if (q.light == sun) sun_rays.push_back(q);
    glm::vec2 u[kRays];
    copy.get2d_set(u);
    std::vector<dl::ShadowRay> expected;
    for (const glm::vec2 uj : u) {
      const dl::LightSample s = lights.sample(sun, sp.point, sp.normal, uj);
      const float cos_theta = glm::dot(sp.normal, s.wi);
      if (s.pdf <= 0.0f || cos_theta <= 0.0f) continue;
      const vec3 f = bsdf ? bsdf->eval(sp.normal, s.wi, sp.wo) : vec3(1.0f / std::numbers::pi_v<float>);
      const vec3 value = f * s.Le * (cos_theta / s.pdf);
      if (value == vec3(0.0f)) continue;
      expected.push_back(dl::ShadowRay{dl::Scene::spawn(sp.point, sp.normal, s.wi), value * (1.0f / kRays), sun});
    }
    ASSERT_EQ(sun_rays.size(), expected.size()) << "point " << p;
    for (std::size_t q = 0; q < expected.size(); ++q) {
      EXPECT_EQ(sun_rays[q].value, expected[q].value) << "point " << p << ", ray " << q;
      EXPECT_EQ(sun_rays[q].ray.origin, expected[q].ray.origin);
      EXPECT_EQ(sun_rays[q].ray.direction, expected[q].ray.direction);
      EXPECT_EQ(sun_rays[q].ray.tmax, expected[q].ray.tmax);
      ++compared;
    }
  }
  EXPECT_GT(compared, 100) << "too few of the sun's rays were compared";
}

}  // namespace
