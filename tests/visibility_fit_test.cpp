// dlfit's visibility fit (tools/dlfit/visibility_fit.h) on data gathered from the wall room
// (test_support.h: two halves of a room split by a wall, each lit by its own lamps, which the
// light tree's unoccluded bounds cannot tell apart):
//   1. the fit learns the wall: the predicted variance falls, on the fitted data and on held-out
//      data of another seed, and the weights hide each half's lamps from the other half's floor;
//   2. the union estimator with the fitted grid is unbiased against per-light at floor points,
//      within bounds from the samples' own variance;
//   3. the evaluation at zero weights is the tree's; refusals: version 2 data, another tree,
//      nothing to fit; a stop request.

#include "visibility_fit.h"

#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/reference_gathering.h>
#include <directlight/scene.h>

#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

namespace {

using glm::vec3;

dl::ReferenceData gather(const dl::Scene& scene, std::uint64_t seed, int pixels = 1024, int leaf = 1) {
  dl::ReferenceOptions o;
  o.pixels = pixels;
  o.samples = 16;
  o.seed = seed;
  o.threads = 2;
  o.estimator.mode = dl::EstimatorMode::Union;
  o.estimator.tree_leaf_size = leaf;
  return dl::gather_reference(scene, o);
}

struct Fitted {
  std::unique_ptr<dl::Scene> scene;
  std::vector<dl::ReferenceData> data, held_out;
  dlfit::VisibilityFitResult result;
};

const Fitted& wall_fit() {
  static const Fitted f = [] {
    Fitted r;
    r.scene = std::make_unique<dl::Scene>(dltest::wall_room({32, 24}));
    r.data.push_back(gather(*r.scene, 1));
    r.held_out.push_back(gather(*r.scene, 2));
    dlfit::VisibilityFitOptions o;
    o.threads = 2;
    r.result = dlfit::fit_visibility(r.data, o);
    return r;
  }();
  return f;
}

// --- 1. The fit learns the wall ------------------------------------------------------------------

TEST(VisibilityFit, LearnsTheWall) {
  const Fitted& f = wall_fit();
  const dlfit::VisibilityFitResult& r = f.result;
  std::printf("  %dx%dx%d cells, %d weights; predicted variance %.4g -> %.4g (tree -> fitted), %d iterations, %.2f s\n",
              r.grid.cells.x, r.grid.cells.y, r.grid.cells.z, r.grid.weights(), r.before.predicted_variance,
              r.after.predicted_variance, r.iterations, r.seconds);
  EXPECT_TRUE(r.successful);
  EXPECT_EQ(r.dropped_terms, 0u);
  EXPECT_LT(r.after.objective, r.before.objective);
  // Half of each floor point's choices go to lamps it cannot see: the tree's variance is far
  // above what knowing the wall gives.
  EXPECT_LT(r.after.predicted_variance, 0.6 * r.before.predicted_variance);
  const dlfit::Evaluation tree = dlfit::evaluate_visibility(f.held_out, [&] {
    dl::VisibilityGrid zero = r.grid;
    std::fill(zero.log_weight.begin(), zero.log_weight.end(), 0.0f);
    return zero;
  }());
  const dlfit::Evaluation fitted = dlfit::evaluate_visibility(f.held_out, r.grid);
  std::printf("  held out: %.4g -> %.4g\n", tree.predicted_variance, fitted.predicted_variance);
  EXPECT_LT(fitted.predicted_variance, 0.7 * tree.predicted_variance);

  // On the left floor the right lamps' root lanes are weighed down against the left ones', and
  // the other way round: compare the mean weights of the root lanes holding only one side's
  // lamps (below the root, siblings are of one side: their weights stay near 0).
  const dl::ReferenceData& d = f.data[0];
  std::vector<int> side(d.lanes(), 0);  // -1 left lamps only, +1 right only, 0 mixed
  for (std::size_t i = 0; i < d.lights; ++i) {
    const dl::LuminaireShape& l = f.scene->lights()[i];
    const auto& t = std::get<dl::TriangleLuminaire>(l);
    const int s = t.p0.x < 0 ? -1 : 1;
    for (std::int32_t lane = d.lane_of[i]; lane >= 0; lane = d.lane_parent[std::size_t(lane)]) {
      int& v = side[std::size_t(lane)];
      v = v == 0 || v == s ? s : 2;
    }
  }
  for (int floor_side : {-1, 1}) {
    const vec3 p(0.8f * float(floor_side), 0.0f, 0.0f);
    const float* w = r.grid.log_weight.data() + r.grid.cell(p) * std::size_t(r.grid.weights());
    double own = 0, other = 0;
    int n_own = 0, n_other = 0;
    for (std::size_t l = 0; l < d.lanes(); ++l) {
      if (d.lane_parent[l] >= 0) continue;
      if (side[l] == floor_side) own += double(w[l]), ++n_own;
      if (side[l] == -floor_side) other += double(w[l]), ++n_other;
    }
    ASSERT_GT(n_own, 0);
    ASSERT_GT(n_other, 0);
    EXPECT_GT(own / n_own, other / n_other + 2.0) << "floor side " << floor_side;
  }
}

// --- 2. Unbiased ------------------------------------------------------------------------------

TEST(VisibilityFit, TheUnionWithTheFittedGridMatchesPerLight) {
  const Fitted& f = wall_fit();
  const dl::Scene& scene = *f.scene;
  dl::EstimatorOptions per_light;
  per_light.mode = dl::EstimatorMode::PerLight;
  dl::EstimatorOptions fitted;
  fitted.mode = dl::EstimatorMode::Union;
  fitted.alpha = dl::AlphaStrategy::Fitted;
  fitted.model.visibility = std::make_shared<const dl::VisibilityGrid>(f.result.grid);
  const dl::DirectLighting reference(scene, per_light), union_fitted(scene, fitted);
  const dl::Material white{"white", vec3(0.7f), vec3(0.0f), 0.0f};
  const dl::PhongBsdf phong(white);
  const vec3 points[] = {{-1.2f, 0, 0.3f}, {-0.1f, 0, -0.5f}, {0.15f, 0, 0.4f}, {1.5f, 0, -0.8f}};
  const double z = dltest::sidak_z(static_cast<int>(std::size(points)), 1e-3);
  for (std::size_t k = 0; k < std::size(points); ++k) {
    dl::ShadingPoint sp;
    sp.point = points[k];
    sp.normal = {0, 1, 0};
    sp.wo = glm::normalize(vec3(0.1f, 1.0f, 0.4f));
    sp.bsdf = &phong;
    auto moments = [&](const dl::DirectLighting& d, int n, std::uint64_t seed) {
      double sum = 0, sum2 = 0;
      std::uint64_t rays = 0;
      for (int j = 0; j < n; ++j) {
        dl::Sampler rng(dl::Rng::for_sample(seed, k, static_cast<std::uint64_t>(j)));
        const double v = double(d.estimate(sp, rng, rays).y);
        sum += v;
        sum2 += v * v;
      }
      const double mean = sum / n;
      return std::pair{mean, (sum2 / n - mean * mean) / (n - 1)};
    };
    const auto [ref_mean, ref_var] = moments(reference, 4000, 1);
    const auto [mean, var] = moments(union_fitted, 40000, 2);
    const double sigma = std::sqrt(ref_var + var);
    EXPECT_GT(ref_mean, 0.0) << "point " << k;
    EXPECT_LE(std::abs(mean - ref_mean), z * sigma)
        << "point " << k << ": fitted union " << mean << " vs per-light " << ref_mean << " (sigma " << sigma << ")";
    std::printf("  point %zu: fitted union %.5f +- %.5f, per-light %.5f +- %.5f\n", k, mean, std::sqrt(var),
                ref_mean, std::sqrt(ref_var));
  }
}

// --- 3. Evaluations and refusals --------------------------------------------------------------

TEST(VisibilityFit, ZeroWeightsEvaluateAsTheStart) {
  const Fitted& f = wall_fit();
  dl::VisibilityGrid zero = f.result.grid;
  std::fill(zero.log_weight.begin(), zero.log_weight.end(), 0.0f);
  const dlfit::Evaluation e = dlfit::evaluate_visibility(f.data, zero);
  EXPECT_DOUBLE_EQ(e.objective, f.result.before.objective);
  EXPECT_EQ(e.records, f.data[0].size());
  // Relative weighting changes the objective, not which records count.
  const dlfit::Evaluation rel = dlfit::evaluate_visibility(f.data, zero, dlfit::Weighting::Relative);
  EXPECT_EQ(rel.fitted_records, e.fitted_records);
  EXPECT_NE(rel.objective, e.objective);
}

// --spp weighs the choice's part of the second moment by s = min(1, 3 / spp): the objective and
// the predicted variance are affine in s, the same at 1, 2 and 3 samples (s = 1), and lower with
// strata (the choice's part, sum m1^2 / alpha - (sum m1)^2, is not negative).
TEST(VisibilityFit, StrataWeighTheChoiceLess) {
  const Fitted& f = wall_fit();
  auto at = [&](int spp) { return dlfit::evaluate_visibility(f.data, f.result.grid, dlfit::Weighting::Absolute, spp); };
  const dlfit::Evaluation e1 = at(1), e16 = at(16), e64 = at(64);
  EXPECT_EQ(at(3).objective, e1.objective);
  EXPECT_EQ(at(2).predicted_variance, e1.predicted_variance);
  EXPECT_LT(e64.objective, e16.objective);
  EXPECT_LT(e16.objective, e1.objective);
  EXPECT_LT(e16.predicted_variance, e1.predicted_variance);
  const double t = (1.0 - 3.0 / 16) / (1.0 - 3.0 / 64);
  EXPECT_NEAR(e16.objective - e1.objective, t * (e64.objective - e1.objective), 1e-9 * e1.objective);
  EXPECT_NEAR(e16.predicted_variance - e1.predicted_variance, t * (e64.predicted_variance - e1.predicted_variance),
              1e-9 * e1.predicted_variance);
}

TEST(VisibilityFit, RefusesDataWithoutPositionsOrOfAnotherTree) {
  const Fitted& f = wall_fit();
  dl::ReferenceData old = f.data[0];
  old.has_positions = false;
  const std::vector<dl::ReferenceData> v2{old};
  EXPECT_NE(dltest::error_of([&] { dlfit::fit_visibility(v2); }).find("positions"), std::string::npos);
  dl::ReferenceData no_tree = f.data[0];
  no_tree.lane_of.clear();
  EXPECT_NE(dltest::error_of([&] { dlfit::fit_visibility(std::vector<dl::ReferenceData>{no_tree}); }).find("tree"),
            std::string::npos);
  const std::vector<dl::ReferenceData> mixed{f.data[0], gather(*f.scene, 3, 64, 4)};
  EXPECT_NE(dltest::error_of([&] { dlfit::fit_visibility(mixed); }).find("another light tree"), std::string::npos);
  dl::VisibilityGrid other = f.result.grid;
  other.tree_leaf_size = 4;
  EXPECT_NE(dltest::error_of([&] { dlfit::evaluate_visibility(f.data, other); }).find("not the data's"), std::string::npos);
  dl::ReferenceData dark = f.data[0];
  for (dl::ReferenceEntry& e : dark.entries) e.m1 = e.m2 = 0.0;
  EXPECT_NE(dltest::error_of([&] { dlfit::fit_visibility(std::vector<dl::ReferenceData>{dark}); }).find("nothing to fit"),
            std::string::npos);
}

TEST(VisibilityFit, StopRequestEndsTheFit) {
  const Fitted& f = wall_fit();
  dlfit::VisibilityFitOptions o;
  o.threads = 2;
  o.stop = [] { return true; };
  EXPECT_EQ(dltest::error_of([&] { dlfit::fit_visibility(f.data, o); }), "the fit was stopped");
}

}  // namespace
