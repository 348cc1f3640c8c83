// The samplers (sampler.h): sobol's stratification (every 2D projection of a pixel's first 2^m
// samples is a (0, m, 2)-net, every 1D one is stratified), uniform marginals at any spp,
// independence across dimensions and pixels, determinism; and that sobol pays: at equal spp a
// render's error against a reference is lower than with independent numbers.

#include <directlight/error.h>
#include <directlight/render.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include "sampler_batch.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace {

using dl::Sampler;
using dl::SamplerType;

// The first n samples of `pixel`, dimension by dimension: `dims` 2D dimensions, each preceded by
// a 1D one (the layout of a union estimate: choice, then point).
struct Points {
  std::vector<std::vector<float>> one;     // [dimension][sample]
  std::vector<std::vector<glm::vec2>> two;  // [dimension][sample]
};
Points draw(Sampler& s, std::uint64_t pixel, int n, int dims) {
  Points p;
  p.one.assign(dims, std::vector<float>(n));
  p.two.assign(dims, std::vector<glm::vec2>(n));
  for (int i = 0; i < n; ++i) {
    s.start_pixel_sample(pixel, static_cast<std::uint32_t>(i));
    for (int d = 0; d < dims; ++d) {
      p.one[d][i] = s.get1d();
      p.two[d][i] = s.get2d();
    }
  }
  return p;
}

// Whether n = 2^m points are a (t, m, 2)-net: every elementary interval of area 2^(t - m),
// 2^-k by 2^-(m - t - k), holds 2^t of them.
bool is_net(const std::vector<glm::vec2>& points, int m, int t) {
  const int cells = 1 << (m - t);
  for (int k = 0; k <= m - t; ++k) {
    std::vector<int> count(cells, 0);
    for (const glm::vec2& u : points)
      ++count[(static_cast<int>(u.x * float(1 << k)) << (m - t - k)) +
              static_cast<int>(u.y * float(1 << (m - t - k)))];
    if (std::any_of(count.begin(), count.end(), [&](int c) { return c != 1 << t; })) return false;
  }
  return true;
}

// The union's shadow rays draw a 3D dimension (choice, point): Sobol's first three dimensions.
// The choice with the point's first coordinate is a (0, m, 2)-net, and either with the second a
// (1, m, 2)-net (t = 1: strata of twice the area hold two points each).
TEST(Sobol, EveryPairOfAThreeDimensionalDimensionIsANet) {
  Sampler s(SamplerType::Sobol, 5);
  for (int m = 1; m <= 10; ++m) {
    const int n = 1 << m;
    for (std::uint64_t pixel : {0ull, 7ull, 99999ull}) {
      std::vector<glm::vec2> xy(n), xz(n), yz(n);
      for (int i = 0; i < n; ++i) {
        s.start_pixel_sample(pixel, static_cast<std::uint32_t>(i));
        (void)s.get2d();  // a dimension before, as the pixel jitter is
        const glm::vec3 u = s.get3d();
        ASSERT_TRUE(u.x >= 0 && u.x < 1 && u.y >= 0 && u.y < 1 && u.z >= 0 && u.z < 1);
        xy[i] = {u.x, u.y};
        xz[i] = {u.x, u.z};
        yz[i] = {u.y, u.z};
      }
      EXPECT_TRUE(is_net(xy, m, 0)) << "(x, y), " << n << " samples, pixel " << pixel;
      EXPECT_TRUE(is_net(xz, m, 1)) << "(x, z), " << n << " samples, pixel " << pixel;
      EXPECT_TRUE(is_net(yz, m, 1)) << "(y, z), " << n << " samples, pixel " << pixel;
    }
  }
}

TEST(Sobol, EveryTwoDimensionalProjectionIsANet) {
  Sampler s(SamplerType::Sobol, 7);
  for (int m = 0; m <= 10; ++m) {
    const int n = 1 << m;
    for (std::uint64_t pixel : {0ull, 1ull, 12345ull, 0xffffffffffull}) {
      const Points p = draw(s, pixel, n, 4);
      for (int d = 0; d < 4; ++d) {
        for (const glm::vec2& u : p.two[d]) ASSERT_TRUE(u.x >= 0 && u.x < 1 && u.y >= 0 && u.y < 1);
        EXPECT_TRUE(is_net(p.two[d], m, 0)) << "2D dimension " << d << ", " << n << " samples, pixel " << pixel;
        std::vector<int> count(n, 0);
        for (float u : p.one[d]) ++count[static_cast<int>(u * float(n))];
        for (int c : count) ASSERT_EQ(c, 1) << "1D dimension " << d << ", " << n << " samples";
      }
    }
  }
}

// Any sample count works: pooled over pixels (each its own scramble), the first n samples of
// each are uniform in every dimension and in pairs of dimensions, for n that are not powers of 2.
TEST(Sobol, AnySampleCountIsUniformAndDimensionsAreIndependent) {
  Sampler s(SamplerType::Sobol, 3);
  for (int n : {1, 3, 7, 24, 100}) {
    const int pixels = 40000 / n + 1, bins = 8;
    std::vector<double> plane(bins * bins, 0), across(bins * bins, 0), line(bins, 0);
    double total = 0;
    for (int q = 0; q < pixels; ++q) {
      const Points p = draw(s, static_cast<std::uint64_t>(q), n, 2);
      for (int i = 0; i < n; ++i) {
        auto bin = [&](float u) { return std::min(bins - 1, static_cast<int>(u * float(bins))); };
        plane[bin(p.two[1][i].x) * bins + bin(p.two[1][i].y)] += 1;
        across[bin(p.two[0][i].x) * bins + bin(p.two[1][i].y)] += 1;  // two dimensions apart
        line[bin(p.one[1][i])] += 1;
        total += 1;
      }
    }
    const std::vector<double> e2(bins * bins, total / (bins * bins)), e1(bins, total / bins);
    EXPECT_GT(dltest::chi_square_p_value(plane, e2), 1e-4) << n << " samples: one 2D dimension";
    EXPECT_GT(dltest::chi_square_p_value(across, e2), 1e-4) << n << " samples: two dimensions";
    EXPECT_GT(dltest::chi_square_p_value(line, e1), 1e-4) << n << " samples: a 1D dimension";
  }
}

TEST(Sampler, DeterministicInSeedPixelSampleAndDimension) {
  for (SamplerType type : {SamplerType::Independent, SamplerType::Sobol}) {
    Sampler a(type, 11), b(type, 11), c(type, 12);
    a.start_pixel_sample(5, 3);
    (void)a.get2d();  // drawing from another sample first changes nothing
    a.start_pixel_sample(9, 2);
    b.start_pixel_sample(9, 2);
    c.start_pixel_sample(9, 2);
    const glm::vec2 u = a.get2d(), v = b.get2d();
    const float x = a.get1d(), y = b.get1d();
    EXPECT_EQ(u, v);
    EXPECT_EQ(x, y);
    EXPECT_NE(u, c.get2d()) << "the seed changes nothing";
    Sampler d(type, 11);
    d.start_pixel_sample(10, 2);
    EXPECT_NE(u, d.get2d()) << "neighbouring pixels share numbers";
  }
}

// get2d_with_first: Sobol's dimensions 2 and 3 at the pixel jitter's index. Each of its
// coordinates is stratified in 1D (every Sobol dimension is), and with the jitter it is 4D
// Sobol: the jitter's x with the new point's x is a (0, m, 2)-net for 2^m = 4 and 16 samples.
TEST(Sobol, WithFirstIsStratifiedWithThePixelJitter) {
  Sampler s(SamplerType::Sobol, 21);
  for (int m = 0; m <= 10; ++m) {
    const int n = 1 << m;
    for (std::uint64_t pixel : {0ull, 3ull, 77777ull}) {
      std::vector<glm::vec2> jitter(n), u(n), later(n), cross(n);
      for (int i = 0; i < n; ++i) {
        s.start_pixel_sample(pixel, static_cast<std::uint32_t>(i));
        jitter[i] = s.get2d();
        u[i] = s.get2d_with_first();
        (void)s.get3d();
        later[i] = s.get2d_with_first();  // later dimensions: the same 4D points, scrambled anew
        cross[i] = {jitter[i].x, u[i].x};
      }
      for (const std::vector<glm::vec2>* d : {&u, &later})
        for (int axis = 0; axis < 2; ++axis) {
          std::vector<int> count(n, 0);
          for (const glm::vec2& v : *d) {
            ASSERT_TRUE(v.x >= 0 && v.x < 1 && v.y >= 0 && v.y < 1);
            ++count[static_cast<int>(v[axis] * float(n))];
          }
          for (int c : count) ASSERT_EQ(c, 1) << "axis " << axis << ", " << n << " samples, pixel " << pixel;
        }
      if (m == 2 || m == 4) {
        EXPECT_TRUE(is_net(cross, m, 0)) << n << " samples, pixel " << pixel;
      }
    }
  }
}

// A shadow's edge crossing the pixel and the luminaire: 1 where j.x + u.x < 1 and j.y > u.y, of
// exact integral 1/4 (the area of {a + b < 1} times that of {c > d}). The mean over 4000 pixels
// (each its own scramble) and the variance of their 64-sample means, with the jitter j and the
// point u of each sample from draw(sampler) -> {j, u}.
template <typename Draw>
std::pair<double, double> shadow_edge(Sampler& s, Draw draw) {
  const int n = 64, pixels = 4000;
  std::vector<double> means(pixels);
  double mean = 0, var = 0;
  for (int q = 0; q < pixels; ++q) {
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      s.start_pixel_sample(static_cast<std::uint64_t>(q), static_cast<std::uint32_t>(i));
      const auto [j, u] = draw(s);
      sum += (j.x + u.x < 1.0f && j.y > u.y) ? 1.0 : 0.0;
    }
    means[q] = sum / n;
    mean += means[q] / pixels;
  }
  for (double m : means) var += (m - mean) * (m - mean) / (pixels - 1);
  return {mean, var};
}

// A pairing of the jitter j and the point u, draw(sampler) -> {j, u}, against get2d's dimensions
// paired at random, on the shadow edge: both unbiased, the pairing's variance under 0.6 of get2d's.
template <typename Draw>
void expect_quieter_shadow_edge(const char* name, Draw draw) {
  Sampler s(SamplerType::Sobol, 8);
  const auto [mean0, var0] = shadow_edge(s, [](Sampler& t) {
    const glm::vec2 j = t.get2d();
    return std::pair(j, t.get2d());
  });
  const auto [mean1, var1] = shadow_edge(s, draw);
  EXPECT_NEAR(mean0, 0.25, 4.0 * std::sqrt(var0 / 4000)) << "get2d";
  EXPECT_NEAR(mean1, 0.25, 4.0 * std::sqrt(var1 / 4000)) << name;
  std::printf("  shadow edge at 64 samples: variance %s / get2d = %.3f\n", name, var1 / var0);
  EXPECT_LT(var1, 0.6 * var0) << name << ": variance " << var1 << " against get2d's " << var0;
}

// What get2d_with_first is for: the shadow edge's pixel means vary less than with get2d (0.39 of
// its variance with this seed).
TEST(Sobol, WithFirstLowersTheVarianceOfAShadowEdge) {
  expect_quieter_shadow_edge("get2d_with_first", [](Sampler& t) {
    const glm::vec2 j = t.get2d();
    return std::pair(j, t.get2d_with_first());
  });
}

// Independent numbers, or a first dimension that is not 2D: get2d_with_first is get2d.
TEST(Sampler, WithFirstFallsBackToGet2d) {
  for (SamplerType type : {SamplerType::Independent, SamplerType::Sobol}) {
    Sampler a(type, 4), b(type, 4);
    a.start_pixel_sample(6, 5);
    b.start_pixel_sample(6, 5);
    EXPECT_EQ(a.get1d(), b.get1d());
    EXPECT_EQ(a.get2d_with_first(), b.get2d());
  }
  Sampler a(SamplerType::Independent, 4), b(SamplerType::Independent, 4);
  a.start_pixel_sample(6, 5);
  b.start_pixel_sample(6, 5);
  EXPECT_EQ(a.get2d(), b.get2d());
  EXPECT_EQ(a.get2d_with_first(), b.get2d());
}

// get2d_paired: Sobol's dimensions 0 and 1 at the index of a get2d_paired_first() jitter (on 2
// and 3). Every such dimension is a (0, m, 2)-net of its own for every m (each luminaire's points
// keep their stratification), and with the jitter it is 4D Sobol: the new point's x with the
// jitter's x is a (0, m, 2)-net for 2^m = 4 and 16 samples.
TEST(Sobol, PairedIsANetOfItsOwnAndStratifiedWithTheJitter) {
  Sampler s(SamplerType::Sobol, 23);
  for (int m = 0; m <= 10; ++m) {
    const int n = 1 << m;
    for (std::uint64_t pixel : {0ull, 5ull, 123457ull}) {
      std::vector<glm::vec2> jitter(n), u(n), later(n), cross(n);
      for (int i = 0; i < n; ++i) {
        s.start_pixel_sample(pixel, static_cast<std::uint32_t>(i));
        jitter[i] = s.get2d_paired_first();
        u[i] = s.get2d_paired();
        (void)s.get3d();
        later[i] = s.get2d_paired();  // the same 4D points, scrambled anew
        cross[i] = {u[i].x, jitter[i].x};
      }
      EXPECT_TRUE(is_net(u, m, 0)) << n << " samples, pixel " << pixel;
      EXPECT_TRUE(is_net(later, m, 0)) << n << " samples, pixel " << pixel << ", a later dimension";
      for (int axis = 0; axis < 2; ++axis) {
        std::vector<int> count(n, 0);
        for (const glm::vec2& v : jitter) {
          ASSERT_TRUE(v.x >= 0 && v.x < 1 && v.y >= 0 && v.y < 1);
          ++count[static_cast<int>(v[axis] * float(n))];
        }
        for (int c : count) ASSERT_EQ(c, 1) << "the jitter's axis " << axis << ", " << n << " samples";
      }
      if (m == 2 || m == 4) {
        EXPECT_TRUE(is_net(cross, m, 0)) << n << " samples, pixel " << pixel;
      }
    }
  }
}

// The same for the other pairing: a get2d_paired_first() jitter and a get2d_paired() point.
TEST(Sobol, PairedLowersTheVarianceOfAShadowEdge) {
  expect_quieter_shadow_edge("get2d_paired", [](Sampler& t) {
    const glm::vec2 j = t.get2d_paired_first();
    return std::pair(j, t.get2d_paired());
  });
}

// Without a get2d_paired_first() first dimension, or with independent numbers: get2d. After
// one, get2d_with_first() is get2d_paired().
TEST(Sampler, PairedFallsBackToGet2d) {
  for (SamplerType type : {SamplerType::Independent, SamplerType::Sobol}) {
    Sampler a(type, 4), b(type, 4);
    a.start_pixel_sample(6, 5);
    b.start_pixel_sample(6, 5);
    EXPECT_EQ(a.get2d(), b.get2d());
    EXPECT_EQ(a.get2d_paired(), b.get2d());
  }
  Sampler a(SamplerType::Independent, 4), b(SamplerType::Independent, 4);
  a.start_pixel_sample(6, 5);
  b.start_pixel_sample(6, 5);
  EXPECT_EQ(a.get2d_paired_first(), b.get2d());
  Sampler c(SamplerType::Sobol, 4), d(SamplerType::Sobol, 4);
  c.start_pixel_sample(6, 5);
  d.start_pixel_sample(6, 5);
  EXPECT_EQ(c.get2d_paired_first(), d.get2d_paired_first());
  EXPECT_EQ(c.get2d_with_first(), d.get2d_paired());
}

// get2d_set: n points per sample of one dimension. A pixel's 2^m samples of 2^s points each are
// together a (0, m + s, 2)-net and each sample's 2^s a (0, s, 2)-net, whatever came before the
// dimension; the dimension after it is a net of its own again. Any n and spp: uniform.
TEST(Sobol, SetIsOneNetOverThePixelAndANetPerSample) {
  Sampler s(SamplerType::Sobol, 31);
  for (const int m : {0, 2, 4, 6})
    for (const int sets : {1, 2, 3}) {  // the log2 of the points per sample
      const int n = 1 << sets, spp = 1 << m;
      for (std::uint64_t pixel : {0ull, 7ull, 123456789ull}) {
        std::vector<glm::vec2> all, after;
        for (int i = 0; i < spp; ++i) {
          s.start_pixel_sample(pixel, static_cast<std::uint32_t>(i));
          s.get2d();  // the jitter
          s.get1d();
          std::vector<glm::vec2> u(static_cast<std::size_t>(n));
          s.get2d_set(u);
          EXPECT_TRUE(is_net(u, sets, 0)) << n << " points, sample " << i << ", pixel " << pixel;
          all.insert(all.end(), u.begin(), u.end());
          after.push_back(s.get2d());
        }
        EXPECT_TRUE(is_net(all, m + sets, 0)) << spp << " x " << n << ", pixel " << pixel;
        EXPECT_TRUE(is_net(after, m, 0)) << "the next dimension, " << spp << " samples, pixel " << pixel;
      }
    }
}

TEST(Sampler, SetIsUniformAtAnyCountAndDeterministic) {
  for (SamplerType type : {SamplerType::Independent, SamplerType::Sobol}) {
    Sampler s(type, 5);
    constexpr int kPixels = 400, kSpp = 5, kSet = 3;  // neither a power of two
    double sum_x = 0, sum_y = 0, sum_xy = 0;
    int below = 0, count = 0;
    for (int q = 0; q < kPixels; ++q)
      for (int i = 0; i < kSpp; ++i) {
        s.start_pixel_sample(static_cast<std::uint64_t>(q), static_cast<std::uint32_t>(i));
        glm::vec2 u[kSet];
        s.get2d_set(u);
        for (const glm::vec2& v : u) {
          ASSERT_TRUE(v.x >= 0.0f && v.x < 1.0f && v.y >= 0.0f && v.y < 1.0f);
          sum_x += double(v.x);
          sum_y += double(v.y);
          sum_xy += double(v.x) * double(v.y);
          below += v.x < 0.3f ? 1 : 0;
          ++count;
        }
      }
    // 6000 points: the means' standard error is 0.0037, the fraction's 0.0059.
    EXPECT_NEAR(sum_x / count, 0.5, 0.02) << dl::to_string(type);
    EXPECT_NEAR(sum_y / count, 0.5, 0.02) << dl::to_string(type);
    EXPECT_NEAR(sum_xy / count, 0.25, 0.02) << dl::to_string(type);
    EXPECT_NEAR(double(below) / count, 0.3, 0.03) << dl::to_string(type);
    Sampler a(type, 5), b(type, 5);
    a.start_pixel_sample(9, 2);
    b.start_pixel_sample(9, 2);
    glm::vec2 ua[4], ub[4];
    a.get2d_set(ua);
    b.get2d_set(ub);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(ua[j], ub[j]);
    EXPECT_EQ(a.get2d(), b.get2d()) << "the set is one dimension";
  }
}

TEST(Sampler, NamesParseAndUnknownOnesAreRefused) {
  EXPECT_EQ(dl::parse_sampler_type("sobol"), SamplerType::Sobol);
  EXPECT_EQ(dl::parse_sampler_type("independent"), SamplerType::Independent);
  EXPECT_EQ(dl::to_string(SamplerType::Sobol), "sobol");
  EXPECT_THROW(dl::parse_sampler_type("halton"), dl::Error);
}

// --- That it pays ---------------------------------------------------------------------------

double image_mse(const dl::Film& a, const dl::Film& b) {
  double sum = 0;
  for (std::size_t p = 0; p < a.mean.size(); ++p) {
    const glm::dvec3 d = glm::dvec3(a.mean[p]) - glm::dvec3(b.mean[p]);
    sum += glm::dot(d, d) / 3.0;
  }
  return sum / double(a.mean.size());
}

// At equal spp the sobol film is nearer a high-spp reference than the independent one, on a
// scene of two area lamps, in per-light and in the union; the two are unbiased alike (the
// estimator tests compare every estimator against per-light with sobol numbers). The MSE of a
// film is an average over its pixels, so the comparison does not hang on one pixel's noise.
TEST(Sobol, LowerErrorThanIndependentNumbersAtEqualSamples) {
  const dl::Scene scene(dltest::paper_scene("cornell2.json", {24, 24}));
  for (dl::EstimatorMode mode : {dl::EstimatorMode::PerLight, dl::EstimatorMode::Union}) {
    dl::RenderOptions o;
    o.emitted = false;  // reflected light only: what the estimators change
    o.threads = 2;
    o.estimator.mode = mode;
    o.spp = 4096;
    o.seed = 99;
    o.sampler = SamplerType::Independent;
    const dl::Film reference = dl::render(scene, o);
    for (int spp : {16, 64}) {
      double mse[2] = {0, 0};
      for (int t = 0; t < 2; ++t) {
        o.sampler = t == 0 ? SamplerType::Independent : SamplerType::Sobol;
        o.spp = spp;
        o.seed = 1;
        mse[t] = image_mse(dl::render(scene, o), reference);
      }
      std::printf("  %s at %d spp: MSE sobol / independent = %.3f\n",
                  std::string(dl::to_string(mode)).c_str(), spp, mse[1] / mse[0]);
      EXPECT_LT(mse[1], 0.5 * mse[0]) << dl::to_string(mode) << " at " << spp << " spp";
    }
  }
}

// dlrender's per-light from 32 spp pairs every luminaire's point with the jitter: its image is
// unbiased (its mean over the pixels against an independent 4096 spp film's, within 4 standard
// errors from both films' own variances) and still nearer the reference than independent
// numbers at 64 spp (LowerErrorThanIndependentNumbersAtEqualSamples).
TEST(Sobol, PairedPerLightRenderIsUnbiased) {
  const dl::Scene scene(dltest::paper_scene("cornell2.json", {24, 24}));
  dl::RenderOptions o;
  o.emitted = false;
  o.threads = 2;
  o.estimator.mode = dl::EstimatorMode::PerLight;
  o.spp = 4096;
  o.seed = 99;
  o.sampler = SamplerType::Independent;
  const dl::Film reference = dl::render(scene, o);
  for (int spp : {32, 64, 100}) {
    o.spp = spp;
    o.seed = 3;
    o.sampler = SamplerType::Sobol;
    const dl::Film paired = dl::render(scene, o);
    const double pixels = double(paired.mean.size());
    for (int c = 0; c < 3; ++c) {
      double difference = 0, variance = 0;
      for (std::size_t p = 0; p < paired.mean.size(); ++p) {
        difference += (double(paired.mean[p][c]) - double(reference.mean[p][c])) / pixels;
        variance += (double(paired.mean_variance[p][c]) + double(reference.mean_variance[p][c])) / (pixels * pixels);
      }
      ASSERT_GT(variance, 0.0);
      EXPECT_LT(std::abs(difference), 4.0 * std::sqrt(variance)) << spp << " spp, channel " << c;
    }
  }
}

// The render loop's batch draws (sampler_batch.h) are each sampler's own calls, in order, to the
// bit: samples of several pixels mixed, a sampler drawn more than once in a row (K choices), the
// paired dimension with and without its pairing, both kinds of sampler; and each sampler is left
// at the same dimension.
TEST(SamplerBatch, DrawsTheSamplersOwnNumbers) {
  for (const dl::SamplerType type : {dl::SamplerType::Sobol, dl::SamplerType::Independent}) {
    constexpr std::size_t kSamplers = 40;
    std::vector<dl::Sampler> batch(kSamplers, dl::Sampler(type, 17)), one(kSamplers, dl::Sampler(type, 17));
    std::vector<dl::Sampler*> pointers;
    for (std::size_t k = 0; k < kSamplers; ++k) {
      for (std::vector<dl::Sampler>* v : {&batch, &one}) {
        dl::Sampler& s = (*v)[k];
        s.start_pixel_sample(k / 6, static_cast<std::uint32_t>(k % 6));
        if (k % 3 == 0) s.get2d_paired_first(); else s.get2d();
      }
      pointers.push_back(&batch[k]);
    }
    std::vector<std::uint32_t> which;
    for (std::uint32_t k = 0; k < kSamplers; ++k)
      for (std::uint32_t r = 0; r < 1 + k % 3; ++r) which.push_back(k);
    std::vector<glm::vec3> drawn(which.size());
    dl::detail::SamplerBatch::get3d(pointers.data(), which.data(), which.size(), drawn.data());
    for (std::size_t q = 0; q < which.size(); ++q)
      ASSERT_EQ(drawn[q], one[which[q]].get3d()) << to_string(type) << ", draw " << q;
    std::vector<std::uint32_t> each(kSamplers);
    for (std::uint32_t k = 0; k < kSamplers; ++k) each[k] = k;
    std::vector<glm::vec2> paired(kSamplers);
    dl::detail::SamplerBatch::get2d_paired(pointers.data(), each.data(), kSamplers, paired.data());
    for (std::size_t k = 0; k < kSamplers; ++k) {
      ASSERT_EQ(paired[k], one[k].get2d_paired()) << to_string(type) << ", sampler " << k;
      EXPECT_EQ(batch[k].get1d(), one[k].get1d()) << to_string(type) << ", sampler " << k << " left elsewhere";
    }
    // Sets of 5 points: the 40 samplers' 200 fill the scramble's arrays of 128 once, mid-set.
    constexpr std::size_t kSet = 5;
    std::vector<glm::vec2> sets(kSamplers * kSet);
    dl::detail::SamplerBatch::get2d_set(pointers.data(), each.data(), kSamplers, kSet, sets.data());
    for (std::size_t k = 0; k < kSamplers; ++k) {
      glm::vec2 own[kSet];
      one[k].get2d_set(own);
      for (std::size_t j = 0; j < kSet; ++j)
        ASSERT_EQ(sets[k * kSet + j], own[j]) << to_string(type) << ", sampler " << k << ", point " << j;
    }
    // Samplers with no dimension drawn yet: get2d_paired() is their first, get2d(), and the
    // pairings after it see it as such.
    for (std::size_t k = 0; k < kSamplers; ++k)
      for (std::vector<dl::Sampler>* v : {&batch, &one}) (*v)[k].start_pixel_sample(k, 3);
    dl::detail::SamplerBatch::get2d_paired(pointers.data(), each.data(), kSamplers, paired.data());
    for (std::size_t k = 0; k < kSamplers; ++k) {
      ASSERT_EQ(paired[k], one[k].get2d_paired()) << to_string(type) << ", fresh sampler " << k;
      EXPECT_EQ(batch[k].get2d_with_first(), one[k].get2d_with_first()) << to_string(type) << ", fresh sampler " << k;
    }
  }
}

}  // namespace
