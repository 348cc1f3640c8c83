// Tests of the light samplers (light_sampler.h):
//   1. for every strategy, mode and scene: the pmfs sum to 1 (or are all 0 when nothing is
//      chosen), sample() returns pmf() of what it chose, and pmf() is the same when asked again;
//   2. the tree's false-zero rule: at random points of a scene of 65,536 luminaires of every kind
//      (facing away, two-sided, cos^m, spheres), every luminaire that can contribute has pmf > 0;
//   3. chi-square tests of the discrete choice against pmf() (tree, power, estimate);
//   4. the tree with one cluster is the paper's estimate, luminaire for luminaire;
//   5. the tree's union estimate on 65,536 luminaires against per-light at points, within
//      confidence bounds from the samples' own variance;
//   6. refusals (leaf sizes) and `auto` mode;
//   7. the tree's parallel build is the serial one: the same choices, bit for bit.

#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/light_sampler.h>
#include <directlight/scene.h>

#include "light_tree.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

namespace {

using dl::AlphaStrategy;
using dl::EstimatorMode;
using dltest::paper_scene;
using dltest::surface_points;
using dltest::context;
using glm::vec3;

constexpr AlphaStrategy kStrategies[] = {AlphaStrategy::Uniform, AlphaStrategy::Power,
                                         AlphaStrategy::Estimate, AlphaStrategy::Center,
                                         AlphaStrategy::Fitted, AlphaStrategy::Tree};

dl::LightSamplerOptions sampler_options(AlphaStrategy s, bool exclude_sun,
                                        int leaf = 8) {
  dl::LightSamplerOptions o;
  o.strategy = s;
  o.exclude_sun = exclude_sun;
  o.model = dl::AlphaModel{{0.6, 0.4, -1.5, 0.8, 1.2, 0.5, 2.0, 0.02}};
  o.tree_leaf_size = leaf;
  return o;
}

// A 4 x 2 x 4 room (floor y = 0, open at z = +2) whose ceiling holds a grid of nx x nz small
// lamps (2 triangles each) of four kinds, rows in turn: facing down, facing up (away from the
// room: they can never light it), two-sided and tilted, and facing down with cos^8 emission; two
// emissive spheres and an occluding box. With 256 x 128: 65,536 triangle luminaires.
dl::SceneDescription many_lights(int nx, int nz, bool sun = false) {
  dl::SceneDescription d;
  d.materials.push_back({"white", vec3(0.7f), vec3(0.0f), 0.0f});
  d.materials.push_back({"glossy", vec3(0.4f), vec3(0.3f), 30.0f});
  d.materials.push_back({"black", vec3(0.0f), vec3(0.0f), 0.0f});
  d.meshes.push_back(dltest::quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0}, 0));   // floor
  d.meshes.push_back(dltest::quad({-2, 0, -2}, {4, 0, 0}, {0, 2, 0}, 1));   // back wall
  d.meshes.push_back(dltest::quad({-2, 0, -2}, {0, 2, 0}, {0, 0, 4}, 0));   // left wall
  d.meshes.push_back(dltest::quad({-0.5f, 0.8f, -0.5f}, {1, 0, 0}, {0, 0, 1}, 0));  // occluder top
  d.meshes.push_back(dltest::quad({-0.5f, 0.0f, 0.5f}, {1, 0, 0}, {0, 0.8f, 0}, 0));  // and front
  dl::TriangleMesh kinds[4];
  for (int k = 0; k < 4; ++k) kinds[k].material = 2;
  kinds[0].emission.radiance = {4, 4, 4};
  kinds[1].emission.radiance = {50, 50, 50};  // bright, but facing away
  kinds[2].emission.radiance = {2, 3, 4};
  kinds[2].emission.two_sided = true;
  kinds[3].emission.radiance = {6, 4, 2};
  kinds[3].emission.exponent = 8;
  const float size = 3.6f / nx, depth = 3.6f / nz;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < nz; ++j) {
      const int k = i % 4;
      dl::TriangleMesh& m = kinds[k];
      const vec3 c(-1.8f + size * i, 1.95f, -1.8f + depth * j);
      const auto base = static_cast<unsigned>(m.positions.size());
      const vec3 a(0.8f * size, 0, 0), b(0, 0, 0.8f * depth);
      if (k == 1) {  // b x a = +y... listed the other way round: facing up
        m.positions.insert(m.positions.end(), {c, c + b, c + a + b, c + a});
      } else if (k == 2) {
        const vec3 t = a + vec3(0, 0.3f * a.x, 0);
        m.positions.insert(m.positions.end(), {c, c + t, c + t + b, c + b});
      } else {
        m.positions.insert(m.positions.end(), {c, c + a, c + a + b, c + b});
      }
      m.indices.push_back({base, base + 1, base + 2});
      m.indices.push_back({base, base + 2, base + 3});
    }
  for (auto& m : kinds) d.meshes.push_back(m);
  dl::Sphere a;
  a.center = {1.3f, 0.4f, -1.2f};
  a.radius = 0.2f;
  a.material = 2;
  a.emission.radiance = {8, 6, 3};
  dl::Sphere b = a;
  b.center = {-1.5f, 1.2f, 1.0f};
  b.radius = 0.05f;
  b.emission.radiance = {30, 30, 60};
  d.spheres = {a, b};
  if (sun) {
    dl::Sun s;
    s.direction = glm::normalize(vec3(0.3f, 1.0f, 0.5f));
    s.irradiance = {2, 2, 2};
    d.sun = s;
  }
  d.camera.position = {0, 1, 5};
  d.camera.look_at = {0, 0.8f, 0};
  d.camera.resolution = {16, 16};
  return d;
}

// Points in the room with random normals (some facing the lamps, some away).
std::vector<std::pair<vec3, vec3>> room_points(int n, std::uint64_t seed) {
  std::vector<std::pair<vec3, vec3>> points;
  dl::Rng rng(seed, 0);
  for (int k = 0; k < n; ++k) {
    const vec3 p(-1.9f + 3.8f * rng.uniform(), 1.94f * rng.uniform(), -1.9f + 3.8f * rng.uniform());
    const float z = 1.0f - 2.0f * rng.uniform(), phi = 6.2831853f * rng.uniform();
    const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    points.push_back({p, {r * std::cos(phi), z, r * std::sin(phi)}});
  }
  return points;
}

// --- 1. pmf and sample agree, the pmfs are a distribution ---------------------------------

void check_distribution(const dl::Scene& scene, const std::vector<std::pair<vec3, vec3>>& points,
                        const std::string& name) {
  const dl::LightSet& lights = scene.lights();
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.3f), 20.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  for (bool exclude_sun : {false, true})
    for (AlphaStrategy s : kStrategies) {
      const auto sampler = dl::create_light_sampler(lights, sampler_options(s, exclude_sun));
      const std::string what = name + ", " + std::string(dl::to_string(s)) +
                               (exclude_sun ? ", sun+union" : ", union");
      for (std::size_t k = 0; k < points.size(); ++k) {
        const auto& [x, n] = points[k];
        const dl::LightSampleContext ctx = context(x, n, k % 2 ? &glossy_bsdf : nullptr);
        dltest::expect_choice_is_the_pmf(*sampler, ctx, lights.size(), k, 32, what + ", point " + std::to_string(k));
      }
    }
}

TEST(LightSampler, PmfsAreADistributionAndSampleReturnsThePmf) {
  for (const char* file : {"cornell2.json", "cornell32.json", "sunroom.json", "spheres.json",
                           "figure10.json"}) {
    const dl::Scene scene(paper_scene(file, {10, 8}));
    check_distribution(scene, surface_points(scene, 3), file);
  }
  const dl::Scene many(many_lights(16, 16, true));  // 512 triangles, 2 spheres and a sun
  check_distribution(many, room_points(100, 5), "many_lights(16)");
}

// Many points at once (sample_points: the tree's interleaved descents) choose as each point
// alone does, to the bit: groups of 1 to 9 points (a short last group), glossy and Lambertian
// points, u at 0 and near 1, every strategy, with and without the sun in the choice.
TEST(LightSampler, ManyPointsAtOnceChooseAsEachAlone) {
  const dl::Scene many(many_lights(16, 16, true));
  const dl::LightSet& lights = many.lights();
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.3f), 20.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  const auto points = room_points(45, 11);
  std::vector<dl::LightSampleContext> ctx;
  std::vector<float> u;
  dl::Rng rng(7, 1);
  for (std::size_t k = 0; k < points.size(); ++k) {
    ctx.push_back(context(points[k].first, points[k].second, k % 3 ? nullptr : &glossy_bsdf));
    u.push_back(k % 11 == 0 ? 0.0f : k % 11 == 1 ? 0.99999994f : rng.uniform());
  }
  for (bool exclude_sun : {false, true})
    for (AlphaStrategy s : kStrategies) {
      const auto sampler = dl::create_light_sampler(lights, sampler_options(s, exclude_sun));
      int chosen = 0;
      for (std::size_t group = 1; group <= 9; ++group)
        for (std::size_t j0 = 0; j0 + group <= ctx.size(); j0 += group) {
          std::vector<dl::SampledLight> out(group, dl::SampledLight{99, -1.0f});
          sampler->sample_points(std::span(ctx).subspan(j0, group), std::span(u).subspan(j0, group), out);
          for (std::size_t k = 0; k < group; ++k) {
            const dl::SampledLight one = sampler->sample(ctx[j0 + k], u[j0 + k]).value_or(dl::SampledLight{});
            ASSERT_EQ(out[k].index, one.index) << dl::to_string(s) << ", group " << group << ", point " << j0 + k;
            ASSERT_EQ(out[k].p, one.p) << dl::to_string(s) << ", group " << group << ", point " << j0 + k;
            chosen += one.p > 0.0f;
          }
        }
      EXPECT_GT(chosen, 100) << dl::to_string(s);
    }
}

// --- 2. The tree's false-zero rule -----------------------------------------------------------

TEST(LightTree, EveryLuminaireThatCanContributeHasAPositivePmf) {
  const dl::Scene scene(many_lights(256, 128, true));
  const dl::LightSet& lights = scene.lights();
  ASSERT_EQ(lights.size(), 65536u + 3u);
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.5f), 200.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  for (int leaf : {1, 8, 16}) {
    const auto tree = dl::create_light_sampler(
        lights, sampler_options(AlphaStrategy::Tree, false, leaf));
    std::vector<float> pmf(lights.size());
    int contributing = 0, refused = 0, points = 0;
    for (const auto& [x, n] : room_points(24, 9)) {
      ++points;
      tree->pmfs(context(x, n, points % 2 ? &glossy_bsdf : nullptr), pmf);
      double sum = 0;
      const int before = contributing;
      for (std::size_t i = 0; i < lights.size(); ++i) {
        sum += double(pmf[i]);
        if (!lights.can_contribute(i, x, n)) {
          refused += pmf[i] == 0.0f;
          continue;
        }
        ++contributing;
        ASSERT_GT(pmf[i], 0.0f) << "leaf " << leaf << ", luminaire " << i << " at (" << x.x << ", "
                                << x.y << ", " << x.z << ")";
      }
      // Where nothing can contribute, the bounds may prove it (sum 0) or not (sum 1).
      if (contributing > before || sum > 0.5) {
        EXPECT_NEAR(sum, 1.0, 1e-4) << "leaf " << leaf;
      }
    }
    // The bounds must also prove something: most of what cannot contribute gets nothing (the
    // up-facing quarter of the lamps, and everything behind the tangent planes).
    std::printf("  leaf %d: %d luminaire-points can contribute; of the others %d have pmf 0\n",
                leaf, contributing, refused);
    EXPECT_GT(refused, 24 * 16384 / 2) << "leaf " << leaf;
  }
}

// --- 3. Chi-square of the discrete choice ----------------------------------------------------

TEST(LightSampler, ChoiceFitsThePmf) {
  const dl::Scene scene(many_lights(12, 12, true));  // 288 triangles, 2 spheres and a sun
  const dl::LightSet& lights = scene.lights();
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.3f), 20.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  const auto points = room_points(6, 21);
  constexpr int kSamples = 100000;
  constexpr AlphaStrategy kTested[] = {AlphaStrategy::Power, AlphaStrategy::Estimate,
                                       AlphaStrategy::Tree};
  const double significance = 0.01 / (std::size(kTested) * points.size());  // Bonferroni
  for (AlphaStrategy s : kTested) {
    const auto sampler = dl::create_light_sampler(lights, sampler_options(s, false));
    for (std::size_t k = 0; k < points.size(); ++k) {
      const auto& [x, n] = points[k];
      const dl::LightSampleContext ctx = context(x, n, &glossy_bsdf);
      std::vector<double> observed(lights.size(), 0.0), expected(lights.size());
      std::vector<float> pmf(lights.size());
      sampler->pmfs(ctx, pmf);
      for (std::size_t i = 0; i < lights.size(); ++i) expected[i] = double(pmf[i]) * kSamples;
      dl::Rng rng(31, k);
      int nothing = 0;
      for (int j = 0; j < kSamples; ++j) {
        const auto c = sampler->sample(ctx, rng.uniform());
        if (c) observed[c->index] += 1; else ++nothing;
      }
      double chi2 = 0;
      int dof = 0;
      const double p = dltest::chi_square_p_value(observed, expected, &chi2, &dof);
      std::string worst;
      if (p < significance) {
        for (std::size_t i = 0; i < lights.size(); ++i)
          if (std::abs(observed[i] - expected[i]) > 4 * std::sqrt(expected[i] + 1))
            worst += "  luminaire " + std::to_string(i) + ": observed " +
                     std::to_string(observed[i]) + ", expected " + std::to_string(expected[i]) + "\n";
      }
      EXPECT_GE(p, significance) << dl::to_string(s) << ", point " << k << ": chi2 " << chi2
                                 << " with " << dof << " dof, " << nothing << " empty\n" << worst;
    }
  }
}

// --- 4. One cluster is the estimate ------------------------------------------------------------

TEST(LightTree, OneClusterIsThePaperEstimate) {
  const dl::Scene scene(paper_scene("cornell32.json", {10, 8}));
  const dl::LightSet& lights = scene.lights();
  ASSERT_LE(lights.size(), 64u);
  const auto tree = dl::create_light_sampler(
      lights, sampler_options(AlphaStrategy::Tree, false, static_cast<int>(lights.size())));
  const auto estimate =
      dl::create_light_sampler(lights, sampler_options(AlphaStrategy::Estimate, false));
  std::vector<float> a(lights.size()), b(lights.size());
  for (const auto& [x, n] : surface_points(scene, 4)) {
    tree->pmfs(context(x, n, nullptr), a);
    estimate->pmfs(context(x, n, nullptr), b);
    for (std::size_t i = 0; i < lights.size(); ++i) {
      if (b[i] > 0) {
        ASSERT_NEAR(a[i], b[i], 1e-6f) << "luminaire " << i;
      } else {
        // Where nothing can contribute the cluster still spreads its mass (each returns 0).
        ASSERT_TRUE(a[i] == 0.0f || std::all_of(b.begin(), b.end(), [](float v) { return v == 0; }));
      }
    }
  }
}

// --- 5. The tree's estimate on 65,536 luminaires against per-light ---------------------------

TEST(LightTree, UnionOnManyLuminairesMatchesPerLight) {
  const dl::Scene scene(many_lights(256, 128));
  const dl::Material white{"white", vec3(0.7f), vec3(0.0f), 0.0f};
  const dl::Material glossy{"glossy", vec3(0.4f), vec3(0.3f), 30.0f};
  dl::EstimatorOptions per_light;
  per_light.mode = EstimatorMode::PerLight;
  dl::EstimatorOptions tree;
  tree.mode = EstimatorMode::Union;
  tree.alpha = AlphaStrategy::Tree;
  const dl::DirectLighting reference(scene, per_light), union_tree(scene, tree);
  // Floor points in the open, beside and under the occluder, a wall point, a glossy wall point.
  const struct {
    vec3 p, n;
    const dl::Material* m;
  } points[] = {{{0.3f, 0.0f, 1.2f}, {0, 1, 0}, &white},
                {{0.6f, 0.0f, 0.0f}, {0, 1, 0}, &white},
                {{0.0f, 0.0f, 0.0f}, {0, 1, 0}, &white},
                {{-2.0f, 1.0f, 0.3f}, {1, 0, 0}, &white},
                {{0.5f, 1.2f, -2.0f}, {0, 0, 1}, &glossy}};
  const double z = dltest::sidak_z(3 * static_cast<int>(std::size(points)), 1e-3);
  for (std::size_t k = 0; k < std::size(points); ++k) {
    dl::ShadingPoint sp;
    sp.point = points[k].p;
    sp.normal = points[k].n;
    sp.wo = glm::normalize(vec3(0.2f, 0.9f, 0.3f) + points[k].n);
    const dl::PhongBsdf phong(*points[k].m);
    sp.bsdf = &phong;
    auto moments = [&](const dl::DirectLighting& d, int n, std::uint64_t seed) {
      glm::dvec3 sum(0.0), sum2(0.0);
      std::uint64_t rays = 0;
      for (int j = 0; j < n; ++j) {
        dl::Sampler rng(dl::Rng::for_sample(seed, k, j));
        const glm::dvec3 v(d.estimate(sp, rng, rays));
        sum += v;
        sum2 += v * v;
      }
      const glm::dvec3 mean = sum / double(n);
      return std::pair{mean, (sum2 / double(n) - mean * mean) / double(n - 1)};
    };
    const auto [ref_mean, ref_var] = moments(reference, 24, 1);
    const auto [mean, var] = moments(union_tree, 400000, 2);
    for (int c = 0; c < 3; ++c) {
      const double sigma = std::sqrt(ref_var[c] + var[c]);
      EXPECT_LE(std::abs(mean[c] - ref_mean[c]), z * sigma)
          << "point " << k << ", channel " << c << ": tree " << mean[c] << " vs per-light "
          << ref_mean[c] << " (sigma " << sigma << ")";
      EXPECT_GT(ref_mean[c], 0.0) << "point " << k << ": a point no lamp reaches tests nothing";
    }
    std::printf("  point %zu: tree %.5f +- %.5f, per-light %.5f +- %.5f (green)\n", k, mean.y,
                std::sqrt(var.y), ref_mean.y, std::sqrt(ref_var.y));
  }
}

// --- 6. Refusals and the automatic mode --------------------------------------------------------

TEST(LightTree, RefusesLeafSizesOutOfRange) {
  const dl::Scene scene(paper_scene("cornell2.json", {4, 4}));
  for (int leaf : {0, -3, 65, 1000}) {
    try {
      dl::create_light_sampler(scene.lights(), sampler_options(AlphaStrategy::Tree, false, leaf));
      ADD_FAILURE() << "leaf size " << leaf << " accepted";
    } catch (const dl::Error& e) {
      EXPECT_NE(std::string(e.what()).find("leaf size"), std::string::npos) << e.what();
    }
  }
  for (int leaf : {1, 64})
    EXPECT_NO_THROW(
        dl::create_light_sampler(scene.lights(), sampler_options(AlphaStrategy::Tree, false, leaf)));
}

TEST(LightTree, SceneWithoutLuminairesChoosesNothing) {
  dl::SceneDescription d = many_lights(2, 2);
  d.meshes.resize(5);  // the room alone
  d.spheres.clear();
  const dl::Scene scene(d);
  ASSERT_TRUE(scene.lights().empty());
  for (AlphaStrategy s : kStrategies) {
    const auto sampler = dl::create_light_sampler(scene.lights(), sampler_options(s, false));
    EXPECT_FALSE(sampler->sample(context({0, 1, 0}, {0, 1, 0}, nullptr), 0.5f)) << dl::to_string(s);
  }
}

TEST(EstimatorMode, AutoIsSunPlusUnionWithASunElsePerLightUpTo32Luminaires) {
  const dl::Scene with_sun(paper_scene("sunroom.json", {4, 4}));
  const dl::Scene without(paper_scene("cornell32.json", {4, 4}));
  const dl::Scene many(many_lights(6, 6));
  ASSERT_EQ(without.lights().size(), dl::kAutoPerLightMax);
  ASSERT_GT(many.lights().size(), dl::kAutoPerLightMax);
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Auto, with_sun.lights()), EstimatorMode::SunPlusUnion);
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Auto, without.lights()), EstimatorMode::PerLight);
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Auto, many.lights()), EstimatorMode::Union);
  // Another alpha than the default asks for the union that uses it.
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Auto, without.lights(), AlphaStrategy::Estimate),
            EstimatorMode::Union);
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Auto, with_sun.lights(), AlphaStrategy::Estimate),
            EstimatorMode::SunPlusUnion);
  EXPECT_EQ(dl::resolve_mode(EstimatorMode::Union, with_sun.lights()), EstimatorMode::Union);
  dl::EstimatorOptions o;
  EXPECT_EQ(o.mode, EstimatorMode::Auto);
  EXPECT_EQ(dl::DirectLighting(with_sun, o).options().mode, EstimatorMode::SunPlusUnion);
  EXPECT_EQ(dl::DirectLighting(without, o).options().mode, EstimatorMode::PerLight);
  EXPECT_EQ(dl::parse_estimator_mode("auto"), EstimatorMode::Auto);
  EXPECT_EQ(dl::parse_alpha_strategy("tree"), AlphaStrategy::Tree);
  EXPECT_THROW(dl::parse_alpha_strategy("trees"), dl::Error);
}

// --- 7. The parallel build ------------------------------------------------------------------

// n random small triangles in [-2, 2]^3 of every kind (one- and two-sided, cos^4) and random
// powers over three decades, every 97th luminaire a sphere: no two nodes' sums alike.
dl::LightSet random_luminaires(int n, std::uint64_t seed) {
  dl::Rng rng(seed, 0);
  const auto point = [&] { return vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 4.0f - 2.0f; };
  std::vector<dl::LuminaireShape> shapes;
  for (int i = 0; i < n; ++i) {
    if (i % 97 == 0) {
      dl::SphereLuminaire s{point(), 0.01f + 0.02f * rng.uniform(), {}};
      s.emission.radiance = vec3(10.0f * rng.uniform());
      shapes.emplace_back(s);
      continue;
    }
    dl::TriangleLuminaire t{};
    t.p0 = point();
    t.e1 = 0.025f * point();
    t.e2 = 0.025f * point();
    const vec3 c = glm::cross(t.e1, t.e2);
    t.area = 0.5f * glm::length(c);
    t.normal = glm::normalize(c);
    t.emission.radiance = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * std::pow(10.0f, 3.0f * rng.uniform());
    t.emission.two_sided = i % 5 == 0;
    t.emission.exponent = i % 7 == 0 ? 4.0f : 0.0f;
    shapes.emplace_back(t);
  }
  return dl::LightSet(std::move(shapes), dl::SamplingOptions{});
}

// Built in an arena of one thread the tree is the serial build; in one of two, its parallel top
// (above 4096 luminaires) with the subtrees spliced in. Both must give the same lanes, pmfs and
// choices, bit for bit, at random points: else renders would depend on the thread count.
TEST(LightTree, ParallelBuildIsTheSerialOne) {
  const dl::LightSet lights = random_luminaires(20000, 5);
  for (int leaf : {1, 8}) {
    const dl::LightSamplerOptions o = sampler_options(AlphaStrategy::Tree, false, leaf);
    tbb::task_arena one(1), two(2);
    const auto serial = one.execute([&] { return dl::create_light_sampler(lights, o); });
    const auto parallel = two.execute([&] { return dl::create_light_sampler(lights, o); });
    const dl::detail::TreeLanes a = dl::detail::tree_lanes(*serial), b = dl::detail::tree_lanes(*parallel);
    EXPECT_EQ(a.parent, b.parent) << "leaf " << leaf;
    EXPECT_EQ(a.lane_of, b.lane_of) << "leaf " << leaf;
    dl::Rng rng(9, static_cast<std::uint64_t>(leaf));
    std::vector<float> pa(lights.size()), pb(lights.size());
    int chosen = 0;
    for (int k = 0; k < 8; ++k) {
      const vec3 x = vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 4.0f - 2.0f;
      const vec3 n = glm::normalize(vec3(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5f);
      const dl::LightSampleContext ctx = context(x, n, nullptr);
      serial->pmfs(ctx, pa);
      parallel->pmfs(ctx, pb);
      for (std::size_t i = 0; i < lights.size(); ++i)
        ASSERT_EQ(pa[i], pb[i]) << "leaf " << leaf << ", point " << k << ", luminaire " << i;
      for (int j = 0; j < 500; ++j) {
        const float u = rng.uniform();
        const auto sa = serial->sample(ctx, u), sb = parallel->sample(ctx, u);
        ASSERT_EQ(sa.has_value(), sb.has_value());
        if (!sa) continue;
        ++chosen;
        ASSERT_EQ(sa->index, sb->index) << "leaf " << leaf << ", point " << k << ", u " << u;
        ASSERT_EQ(sa->p, sb->p);
      }
    }
    EXPECT_GT(chosen, 2000) << "leaf " << leaf;  // the points are lit: the choices were compared
  }
}

}  // namespace
