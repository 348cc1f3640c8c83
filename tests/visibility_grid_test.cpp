// Tests of `fitted` as tree x visibility (visibility_grid.h):
//   1. with random grids (extreme weights included), on the paper scenes and the wall room: the
//      pmfs sum to 1, sample() returns pmf() of what it chose, and a chi-square test of the
//      choice against pmf();
//   2. the floor: a grid that gives every lane the lowest weight (or -1e30 in the file) still
//      leaves every luminaire that can contribute pmf > 0;
//   3. dl::visibility_reach (what dlfit differentiates) times the gathered tree_below is the
//      sampler's pmf at the gathered point, for any grid; gathering records positions;
//   4. a grid of zeros is the tree, luminaire for luminaire;
//   5. load_alpha_model: a grid round-trips; params.json without one loads as before; every
//      malformed grid is refused naming the file; a grid of another tree is refused.

#include <directlight/alpha_model.h>
#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/light_sampler.h>
#include <directlight/reference_gathering.h>
#include <directlight/scene.h>
#include <directlight/visibility_grid.h>

#include "light_tree.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using dl::AlphaStrategy;
using dltest::context;
using glm::vec3;

fs::path temp_dir(const std::string& name) { return dltest::temp_dir("visibility_grid_test", name); }

// The tree's weighted lanes in this light set (as the sampler numbers them).
int lanes_of(const dl::LightSet& lights, bool exclude_sun) {
  dl::LightSamplerOptions o;
  o.strategy = AlphaStrategy::Tree;
  o.exclude_sun = exclude_sun;
  return static_cast<int>(dl::detail::tree_lanes(*dl::create_light_sampler(lights, o)).parent.size());
}

// A grid over a box of the scene with random weights in [-range, range], a tenth of them -1e30
// (what the loader clamps to the floor, as here).
std::shared_ptr<dl::VisibilityGrid> random_grid(const dl::LightSet& lights, bool exclude_sun, vec3 lo,
                                                vec3 hi, double range, std::uint64_t seed) {
  auto g = std::make_shared<dl::VisibilityGrid>();
  g->lo = lo;
  g->hi = hi;
  g->cells = {3, 2, 4};
  g->lanes = lanes_of(lights, exclude_sun);
  dl::Rng rng(seed, 0);
  for (std::size_t k = 0; k < g->cell_count() * std::size_t(g->weights()); ++k) {
    const double w = double(rng.uniform()) < 0.1 ? -1e30 : range * (2.0 * double(rng.uniform()) - 1.0);
    g->log_weight.push_back(static_cast<float>(std::clamp(w, -dl::kMaxLogVisibility, dl::kMaxLogVisibility)));
  }
  return g;
}

dl::LightSamplerOptions fitted(std::shared_ptr<const dl::VisibilityGrid> grid, bool exclude_sun) {
  dl::LightSamplerOptions o;
  o.strategy = AlphaStrategy::Fitted;
  o.exclude_sun = exclude_sun;
  o.model.visibility = std::move(grid);
  return o;
}

struct Named {
  std::string name;
  dl::SceneDescription description;
};

std::vector<Named> scenes() {
  std::vector<Named> s;
  for (const char* file : {"cornell32.json", "sunroom.json", "spheres.json"})
    s.push_back({file, dltest::paper_scene(file, {8, 6})});
  s.push_back({"wall_room", dltest::wall_room({12, 8})});
  return s;
}

// --- 1. A distribution, sampled as it says ----------------------------------------------------

TEST(TreeTimesVisibility, PmfsAreADistributionAndSampleReturnsThePmf) {
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.3f), 20.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  for (const Named& named : scenes()) {
    const dl::Scene scene(named.description);
    const dl::LightSet& lights = scene.lights();
    const auto points = dltest::surface_points(scene, 3);
    vec3 lo(1e30f), hi(-1e30f);
    for (const auto& [p, n] : points) lo = glm::min(lo, p), hi = glm::max(hi, p);
    for (bool exclude_sun : {false, true}) {
      const auto sampler = dl::create_light_sampler(
          lights, fitted(random_grid(lights, exclude_sun, lo, hi, 6.0, 11), exclude_sun));
          for (std::size_t k = 0; k < points.size(); ++k) {
        const auto& [x, n] = points[k];
        const std::string what = named.name + (exclude_sun ? ", sun+union" : ", union") + ", point " + std::to_string(k);
        const dl::LightSampleContext ctx = context(x, n, k % 2 ? &glossy_bsdf : nullptr);
        dltest::expect_choice_is_the_pmf(*sampler, ctx, lights.size(), k, 16, what);
      }
    }
  }
}

TEST(TreeTimesVisibility, ChoiceFitsThePmf) {
  const dl::Scene scene(dltest::paper_scene("sunroom.json", {6, 4}));  // 5 luminaires and the sun
  const dl::Scene many(dltest::paper_scene("cornell32.json", {6, 4}));
  constexpr int kSamples = 40000;
  int tested = 0;
  for (const dl::Scene* s : {&scene, &many}) {
    const dl::LightSet& lights = s->lights();
    const auto points = dltest::surface_points(*s, 5);
    vec3 lo(1e30f), hi(-1e30f);
    for (const auto& [p, n] : points) lo = glm::min(lo, p), hi = glm::max(hi, p);
    const auto sampler = dl::create_light_sampler(lights, fitted(random_grid(lights, false, lo, hi, 4.0, 7), false));
    const double significance = 0.01 / 8;  // Bonferroni over the 8 points
    for (std::size_t k = 0; k < points.size() && k < 8; k += 2) {  // every other: the camera's normals
      const auto& [x, n] = points[k * 3 % points.size()];
      const dl::LightSampleContext ctx = context(x, n, nullptr);
      std::vector<float> pmf(lights.size());
      sampler->pmfs(ctx, pmf);
      std::vector<double> observed(lights.size(), 0.0), expected(lights.size());
      for (std::size_t i = 0; i < lights.size(); ++i) expected[i] = double(pmf[i]) * kSamples;
      dl::Rng rng(31, k);
      for (int j = 0; j < kSamples; ++j)
        if (const auto c = sampler->sample(ctx, rng.uniform())) observed[c->index] += 1;
      double chi2 = 0;
      int dof = 0;
      const double p = dltest::chi_square_p_value(observed, expected, &chi2, &dof);
      EXPECT_GE(p, significance) << "point " << k << ": chi2 " << chi2 << " with " << dof << " dof";
      ++tested;
    }
  }
  EXPECT_GE(tested, 6);
}

// --- 2. The floor ------------------------------------------------------------------------------

TEST(TreeTimesVisibility, TheFloorKeepsEveryContributingLuminaire) {
  for (const Named& named : scenes()) {
    const dl::Scene scene(named.description);
    const dl::LightSet& lights = scene.lights();
    const auto points = dltest::surface_points(scene, 9);
    // Every lane but the first at the floor, the first far above it: the others' shares are as
    // small as a grid can make them.
    auto grid = random_grid(lights, false, vec3(-10.0f), vec3(10.0f), 0.0, 1);
    for (std::size_t k = 0; k < grid->log_weight.size(); ++k)
      grid->log_weight[k] = k % std::size_t(grid->weights()) == 0 ? float(dl::kMaxLogVisibility)
                                                                  : float(-dl::kMaxLogVisibility);
    const auto sampler = dl::create_light_sampler(lights, fitted(grid, false));
    std::vector<float> pmf(lights.size());
    int checked = 0;
    for (const auto& [x, n] : points) {
      sampler->pmfs(context(x, n, nullptr), pmf);
      for (std::size_t i = 0; i < lights.size(); ++i) {
        if (!lights.can_contribute(i, x, n)) continue;
        ++checked;
        ASSERT_GT(pmf[i], 0.0f) << named.name << ", luminaire " << i;
      }
    }
    EXPECT_GT(checked, 0) << named.name;
  }
}

TEST(TreeTimesVisibility, MinusInfinityInTheFileIsTheFloor) {
  const fs::path dir = temp_dir("floor");
  const dl::Scene scene(dltest::wall_room({8, 6}));
  const int lanes = lanes_of(scene.lights(), false);
  std::string weights;
  for (int k = 0; k <= lanes; ++k) weights += std::string(k ? ", " : "") + (k == 0 ? "1e30" : "-1e30");
  const fs::path file = dir / "params.json";
  std::ofstream(file) << R"({"visibility": {"cells": [1, 1, 1], "min": [-3, -1, -2], "max": [3, 3, 2], "lanes": )"
                      << lanes << R"(, "tree_leaf_size": 1, "log_weights": [)" << weights << "]}}";
  const dl::AlphaModel model = dl::load_alpha_model(file.string());
  ASSERT_TRUE(model.visibility);
  EXPECT_FLOAT_EQ(model.visibility->log_weight[0], float(dl::kMaxLogVisibility));
  EXPECT_FLOAT_EQ(model.visibility->log_weight[1], float(-dl::kMaxLogVisibility));
  dl::LightSamplerOptions o;
  o.strategy = AlphaStrategy::Fitted;
  o.model = model;
  const auto sampler = dl::create_light_sampler(scene.lights(), o);
  std::vector<float> pmf(scene.lights().size());
  for (const auto& [x, n] : dltest::surface_points(scene, 2)) {
    sampler->pmfs(context(x, n, nullptr), pmf);
    for (std::size_t i = 0; i < pmf.size(); ++i)
      if (scene.lights().can_contribute(i, x, n)) {
        ASSERT_GT(pmf[i], 0.0f) << "luminaire " << i;
      }
  }
  fs::remove_all(dir);
}

// --- 3. What dlfit differentiates is what the sampler does ------------------------------------

TEST(TreeTimesVisibility, ReachTimesTreeBelowIsTheSamplersPmf) {
  const dl::Material glossy{"glossy", vec3(0.5f), vec3(0.3f), 20.0f};
  const dl::PhongBsdf glossy_bsdf(glossy);
  for (const Named& named : scenes()) {
    const dl::Scene scene(named.description);
    const dl::LightSet& lights = scene.lights();
    const auto points = dltest::surface_points(scene, 6);
    vec3 lo(1e30f), hi(-1e30f);
    for (const auto& [p, n] : points) lo = glm::min(lo, p), hi = glm::max(hi, p);
    for (bool exclude_sun : {false, true}) {
      const auto grid = random_grid(lights, exclude_sun, lo, hi, 5.0, 3);
      const auto weighted = dl::create_light_sampler(lights, fitted(grid, exclude_sun));
      dl::LightSamplerOptions tree_options;
      tree_options.strategy = AlphaStrategy::Tree;
      tree_options.exclude_sun = exclude_sun;
      const auto tree = dl::create_light_sampler(lights, tree_options);
      const dl::detail::TreeLanes lanes = dl::detail::tree_lanes(*tree);
      const std::size_t k = lanes.parent.size();
      std::vector<float> terms(1 + k), p0(lights.size()), pmf(lights.size());
      std::vector<double> reach0(k), reach(k), zero(k + 1, 0.0);
      for (std::size_t j = 0; j < points.size(); ++j) {
        const auto& [x, n] = points[j];
        const dl::LightSampleContext ctx = context(x, n, j % 3 == 0 ? &glossy_bsdf : nullptr);
        dl::detail::tree_visibility_terms(*tree, ctx, terms);
        const std::span<const float> row(terms);
        double s0 = 0, s = 0;
        dl::visibility_reach<double>(lanes.parent, row.subspan(1), row[0], zero.data(), reach0, s0);
        const float* w = grid->log_weight.data() + grid->cell(x) * std::size_t(grid->weights());
        const std::vector<double> wd(w, w + grid->weights());
        dl::visibility_reach<double>(lanes.parent, row.subspan(1), row[0], wd.data(), reach, s);
        tree->pmfs(ctx, p0);
        weighted->pmfs(ctx, pmf);
        for (std::size_t i = 0; i < lights.size(); ++i) {
          const std::int32_t lane = lanes.lane_of[i];
          double predicted = 0.0;
          if (lane < 0) {
            predicted = exclude_sun ? 0.0 : s;  // the sun (or nothing)
            EXPECT_NEAR(double(p0[i]), exclude_sun ? 0.0 : s0, 1e-6) << named.name << ": the sun at w = 0";
          } else if (reach0[std::size_t(lane)] > 0) {
            predicted = reach[std::size_t(lane)] * (double(p0[i]) / reach0[std::size_t(lane)]);
          }
          ASSERT_NEAR(predicted, double(pmf[i]), 1e-5 * (1.0 + double(pmf[i])))
              << named.name << (exclude_sun ? ", sun+union" : ", union") << ", point " << j << ", luminaire " << i;
        }
      }
    }
  }
}

// Gathered data holds each record's position (on a surface of the scene) and tree terms whose
// unweighted reach times tree_below sums, with the sun's share, to 1.
TEST(TreeTimesVisibility, GatheredDataHoldsPositionsAndTreeTerms) {
  const dl::Scene scene(dltest::wall_room({16, 12}));
  dl::ReferenceOptions ro;
  ro.pixels = 256;  // the camera sees sky above the room too
  ro.samples = 2;
  ro.seed = 5;
  ro.threads = 2;
  ro.estimator.mode = dl::EstimatorMode::Union;
  const dl::ReferenceData data = dl::gather_reference(scene, ro);
  ASSERT_TRUE(data.has_positions);
  ASSERT_EQ(data.lane_of.size(), data.lights);
  ASSERT_EQ(data.tree_leaf_size, 1u);
  ASSERT_GT(data.size(), 64u);
  std::vector<double> reach(data.lanes()), zero(data.lanes() + 1, 0.0);
  int floor_points = 0;
  for (std::size_t r = 0; r < data.size(); ++r) {
    const vec3 p = data.points[r].position;
    // On the floor, the back wall, the dividing wall or a lamp.
    const bool on_surface = std::abs(p.y) < 1e-4f || std::abs(p.z + 1.0f) < 1e-4f || std::abs(p.x) < 1e-4f ||
                            std::abs(p.y - 1.9f) < 1e-4f;
    EXPECT_TRUE(on_surface) << "record " << r << " at " << p.x << ", " << p.y << ", " << p.z;
    floor_points += std::abs(p.y) < 1e-4f;
    const auto row = data.terms(r);
    double p_sun = 0;
    dl::visibility_reach<double>(data.lane_parent, row.subspan(1), row[0], zero.data(), reach, p_sun);
    double sum = p_sun;
    bool any = false;
    for (std::size_t i = 0; i < data.lights; ++i) {
      const std::int32_t lane = data.lane_of[i];
      ASSERT_GE(lane, 0);
      sum += reach[std::size_t(lane)] * double(data.record(r)[i].tree_below);
      any |= data.record(r)[i].features.contributes;
    }
    if (any) {
      EXPECT_NEAR(sum, 1.0, 1e-5) << "record " << r;
    }
  }
  EXPECT_GT(floor_points, 10);
}

// --- 4. A grid of zeros is the tree ----------------------------------------------------------

TEST(TreeTimesVisibility, ZeroWeightsAreTheTree) {
  const dl::Scene scene(dltest::paper_scene("cornell32.json", {8, 6}));
  const dl::LightSet& lights = scene.lights();
  auto grid = random_grid(lights, false, vec3(-5.0f), vec3(5.0f), 0.0, 1);
  std::fill(grid->log_weight.begin(), grid->log_weight.end(), 0.0f);
  const auto weighted = dl::create_light_sampler(lights, fitted(grid, false));
  dl::LightSamplerOptions o;
  o.strategy = AlphaStrategy::Tree;
  const auto tree = dl::create_light_sampler(lights, o);
  std::vector<float> a(lights.size()), b(lights.size());
  for (const auto& [x, n] : dltest::surface_points(scene, 4)) {
    weighted->pmfs(context(x, n, nullptr), a);
    tree->pmfs(context(x, n, nullptr), b);
    ASSERT_EQ(a, b);
  }
}

// --- 5. Loading ----------------------------------------------------------------------------------

std::string grid_json(const std::string& cells, const std::string& min, const std::string& max, const std::string& lanes,
                      const std::string& leaf, const std::string& weights, const std::string& extra = "") {
  return R"({"format": "directlight-alpha-model", "visibility": {"cells": )" + cells + R"(, "min": )" + min +
         R"(, "max": )" + max + R"(, "lanes": )" + lanes + R"(, "tree_leaf_size": )" + leaf +
         R"(, "log_weights": )" + weights + extra + "}}";
}

TEST(LoadAlphaModel, AVisibilityGridRoundTrips) {
  const fs::path dir = temp_dir("grid_valid");
  const fs::path file = dir / "params.json";
  std::ofstream(file) << grid_json("[2, 1, 1]", "[-1, 0, -2.5]", "[1, 2, 2.5]", "1", "4", "[0.5, -1, 100, -3]");
  const dl::AlphaModel m = dl::load_alpha_model(file.string());
  ASSERT_TRUE(m.visibility);
  EXPECT_EQ(m.visibility->cells, glm::ivec3(2, 1, 1));
  EXPECT_EQ(m.visibility->lo, vec3(-1, 0, -2.5f));
  EXPECT_EQ(m.visibility->hi, vec3(1, 2, 2.5f));
  EXPECT_EQ(m.visibility->lanes, 1);
  EXPECT_EQ(m.visibility->tree_leaf_size, 4);
  // 100 is clamped to the largest weight.
  EXPECT_EQ(m.visibility->log_weight, (std::vector<float>{0.5f, -1.0f, float(dl::kMaxLogVisibility), -3.0f}));
  EXPECT_EQ(m.visibility->cell(vec3(-0.5f, 1, 0)), 0u);
  EXPECT_EQ(m.visibility->cell(vec3(0.5f, 1, 0)), 1u);
  EXPECT_EQ(m.visibility->cell(vec3(1e30f, -1e30f, std::nanf(""))), 1u);  // clamped, NaN low
  fs::remove_all(dir);
}

TEST(LoadAlphaModel, ParametersWithoutAGridLoadAsBefore) {
  const fs::path dir = temp_dir("no_grid");
  const fs::path file = dir / "params.json";
  std::ofstream(file) << R"({"format": "directlight-alpha-model", "version": 1, "parameters": {"estimate": 0.6,
      "power": 0.4, "distance": -1.5, "cos_receiver": 0.8, "cos_luminaire": 1.2, "solid_angle": 0.5,
      "sun": 2.0, "floor": 0.02}})";
  const dl::AlphaModel m = dl::load_alpha_model(file.string());
  EXPECT_FALSE(m.visibility);
  EXPECT_EQ(m.theta[2], -1.5);
  // And it renders with the six-feature family: the estimator's pmfs are the table's, not a tree's.
  const dl::Scene scene(dltest::paper_scene("cornell32.json", {6, 4}));
  dl::LightSamplerOptions o;
  o.strategy = AlphaStrategy::Fitted;
  o.model = m;
  const auto sampler = dl::create_light_sampler(scene.lights(), o);
  std::vector<dl::LuminaireFeatures> f(scene.lights().size());
  std::vector<double> expected(f.size());
  std::vector<float> pmf(f.size());
  for (const auto& [x, n] : dltest::surface_points(scene, 2)) {
    const dl::LightSampleContext ctx = context(x, n, nullptr);
    dl::luminaire_features(scene.lights(), o, ctx, f);
    dl::fitted_alphas<double>(f, m.theta.data(), expected);
    sampler->pmfs(ctx, pmf);
    for (std::size_t i = 0; i < f.size(); ++i) ASSERT_NEAR(pmf[i], expected[i], 1e-6);
  }
  fs::remove_all(dir);
}

TEST(LoadAlphaModel, EveryMalformedGridIsRefusedNamingTheFile) {
  const fs::path dir = temp_dir("grid_errors");
  const std::string ok_cells = "[2, 1, 1]", ok_min = "[0, 0, 0]", ok_max = "[1, 1, 1]", ok_w = "[0, 0, 0, 0]";
  struct Case {
    std::string name, text, expected;
  };
  const std::vector<Case> cases = {
      {"not-object", R"({"visibility": [1, 2]})", "not an object"},
      {"unknown-key", grid_json(ok_cells, ok_min, ok_max, "1", "1", ok_w, R"(, "colour": 3)"), "unknown key 'colour'"},
      {"missing-key", R"({"visibility": {"cells": [1, 1, 1]}})", "'min' is missing"},
      {"cells-size", grid_json("[2, 1]", ok_min, ok_max, "1", "1", ok_w), "'cells'"},
      {"cells-zero", grid_json("[0, 1, 1]", ok_min, ok_max, "1", "1", ok_w), "'cells'"},
      {"cells-too-many", grid_json("[17, 1, 1]", ok_min, ok_max, "1", "1", ok_w), "'cells'"},
      {"cells-fraction", grid_json("[1.5, 1, 1]", ok_min, ok_max, "1", "1", ok_w), "'cells'"},
      {"min-not-numbers", grid_json(ok_cells, R"([0, "a", 0])", ok_max, "1", "1", ok_w), "'min'"},
      {"max-huge", grid_json(ok_cells, ok_min, "[1, 1e300, 1]", "1", "1", ok_w), "'max'"},
      {"empty-box", grid_json(ok_cells, ok_min, "[1, 0, 1]", "1", "1", ok_w), "box is empty"},
      {"lanes-negative", grid_json(ok_cells, ok_min, ok_max, "-1", "1", ok_w), "'lanes'"},
      {"lanes-too-many", grid_json(ok_cells, ok_min, ok_max, "21", "1", ok_w), "'lanes'"},
      {"leaf-size", grid_json(ok_cells, ok_min, ok_max, "1", "65", ok_w), "'tree_leaf_size'"},
      {"weights-short", grid_json(ok_cells, ok_min, ok_max, "1", "1", "[0, 0, 0]"), "4 numbers"},
      {"weights-long", grid_json(ok_cells, ok_min, ok_max, "1", "1", "[0, 0, 0, 0, 0]"), "4 numbers"},
      {"weights-string", grid_json(ok_cells, ok_min, ok_max, "1", "1", R"([0, 0, "x", 0])"), "entry 2"},
      {"weights-null", grid_json(ok_cells, ok_min, ok_max, "1", "1", "[0, null, 0, 0]"), "entry 1"},
      {"both-families",
       R"({"parameters": {}, "visibility": {"cells": [1, 1, 1], "min": [0, 0, 0], "max": [1, 1, 1], "lanes": 0, "tree_leaf_size": 1, "log_weights": [0]}})",
       "both"},
  };
  for (const Case& c : cases) {
    const fs::path file = dir / (c.name + ".json");
    std::ofstream(file) << c.text;
    const std::string message = dltest::error_of([&] { dl::load_alpha_model(file.string()); });
    EXPECT_NE(message.find(file.string()), std::string::npos) << c.name << ": " << message;
    EXPECT_NE(message.find("visibility"), std::string::npos) << c.name << ": " << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.name << ": " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << c.name << ": not one line";
  }
  fs::remove_all(dir);
}

TEST(TreeTimesVisibility, AGridOfAnotherTreeIsRefused) {
  const dl::Scene scene(dltest::paper_scene("cornell32.json", {6, 4}));
  auto grid = random_grid(scene.lights(), false, vec3(-1.0f), vec3(1.0f), 1.0, 2);
  grid->lanes -= 1;
  grid->log_weight.resize(grid->cell_count() * std::size_t(grid->weights()));
  const std::string message = dltest::error_of([&] { dl::create_light_sampler(scene.lights(), fitted(grid, false)); });
  EXPECT_NE(message.find("lanes"), std::string::npos) << message;
}

}  // namespace
