#pragma once
// What the statistical test suites share (estimator_test, alpha_model_test): the paper scenes at
// a chosen resolution, surface points from them, the Sidak-corrected bound of a suite, and
// Pearson's chi-square test.

#include <directlight/bsdf.h>
#include <directlight/error.h>
#include <directlight/light_sampler.h>
#include <directlight/camera.h>
#include <directlight/direct_lighting.h>
#include <directlight/rng.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include <boost/math/distributions/normal.hpp>
#include <boost/math/special_functions/gamma.hpp>

#include <glm/glm.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace dltest {

// A fresh, empty folder for one test's files: dl_SUITE_NAME in the temporary folder (the suite in
// the name, since ctest runs the suites' programs side by side).
inline std::filesystem::path temp_dir(const std::string& suite, const std::string& name) {
  const std::filesystem::path p = std::filesystem::temp_directory_path() / ("dl_" + suite + "_" + name);
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

// What `f` throws, as a dl::Error's message ("" and a failure if it throws nothing or something
// else).
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const dl::Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw something other than dl::Error: " << e.what();
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

// A shading point that reflects by the library's PhongBsdf of a material (which must outlive it),
// holding the Bsdf itself: not copyable, since the point refers to its own member.
struct PhongPoint : dl::ShadingPoint {
  dl::PhongBsdf phong;
  PhongPoint(const glm::vec3& x, const glm::vec3& n, const glm::vec3& to_viewer, const dl::Material& m)
      : dl::ShadingPoint{x, n, to_viewer, &phong}, phong(m) {}
  PhongPoint(const PhongPoint&) = delete;
  PhongPoint& operator=(const PhongPoint&) = delete;
};

// The quad with corner c and edges e1, e2 (front: e1 x e2) as two triangles.
inline dl::TriangleMesh quad(const glm::vec3& c, const glm::vec3& e1, const glm::vec3& e2,
                             int material = 0) {
  dl::TriangleMesh m;
  m.positions = {c, c + e1, c + e1 + e2, c + e2};
  m.indices = {{0, 1, 2}, {0, 2, 3}};
  m.material = material;
  return m;
}

inline std::filesystem::path scene_file(const std::string& name) {
  return std::filesystem::path(DL_SOURCE_DIR) / "scenes" / name;
}

inline dl::SceneDescription paper_scene(const std::string& name, glm::ivec2 resolution) {
  dl::SceneDescription d = dl::load_scene(scene_file(name));
  d.camera.resolution = resolution;
  return d;
}

// The camera's first hits in a scene (pixel centres), with the normal towards the camera, and
// the same points with a random normal (so that some see no luminaire at all).
inline std::vector<std::pair<glm::vec3, glm::vec3>> surface_points(const dl::Scene& scene,
                                                                   std::uint64_t seed) {
  const dl::PinholeCamera camera(scene.camera());
  std::vector<std::pair<glm::vec3, glm::vec3>> points;
  dl::Rng rng(seed, 0);
  for (int y = 0; y < camera.height(); ++y)
    for (int x = 0; x < camera.width(); ++x) {
      const glm::vec3 dir = camera.direction(x + 0.5f, y + 0.5f);
      const auto hit = scene.intersect({camera.origin(), dir});
      if (!hit) continue;
      points.push_back({hit->point, glm::dot(hit->normal, dir) <= 0 ? hit->normal : -hit->normal});
      const float z = 1.0f - 2.0f * rng.uniform(), phi = 6.2831853f * rng.uniform();
      const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
      points.push_back({hit->point, {r * std::cos(phi), z, r * std::sin(phi)}});
    }
  return points;
}

// A 4 x 2 x 2 room split by a wall at x = 0 (up to y = 1.5, the full depth): above each half, 3
// small lamps facing down (6 triangles a side, the right side's brighter), so that from the floor
// of one half the other half's lamps are fully hidden, which no unoccluded bound knows. The
// camera looks along the wall from the open side (z = +1) and sees both floors. For the learned
// visibility (visibility_grid_test, dlfit_test).
inline dl::SceneDescription wall_room(glm::ivec2 resolution = {24, 16}) {
  dl::SceneDescription d;
  d.materials.push_back({"white", glm::vec3(0.7f), glm::vec3(0.0f), 0.0f});
  d.materials.push_back({"lamp", glm::vec3(0.0f), glm::vec3(0.0f), 0.0f});
  d.meshes.push_back(quad({-2, 0, -1}, {0, 0, 2}, {4, 0, 0}, 0));     // floor, facing up
  d.meshes.push_back(quad({-2, 0, -1}, {4, 0, 0}, {0, 2, 0}, 0));     // back wall
  d.meshes.push_back(quad({0, 0, -1}, {0, 0, 2}, {0, 1.5f, 0}, 0));   // the wall, facing -x
  d.meshes.push_back(quad({0, 0, -1}, {0, 1.5f, 0}, {0, 0, 2}, 0));   // and +x
  for (int side = 0; side < 2; ++side) {
    dl::TriangleMesh lamps;
    lamps.material = 1;
    lamps.emission.radiance = side == 0 ? glm::vec3(3.0f) : glm::vec3(6.0f);
    for (int k = 0; k < 3; ++k) {
      const glm::vec3 c(side == 0 ? -1.6f + 0.5f * k : 0.6f + 0.5f * k, 1.9f, -0.2f);
      const glm::vec3 a(0.3f, 0, 0), b(0, 0, 0.4f);  // a x b = -y: facing down
      const auto base = static_cast<unsigned>(lamps.positions.size());
      lamps.positions.insert(lamps.positions.end(), {c, c + a, c + a + b, c + b});
      lamps.indices.push_back({base, base + 1, base + 2});
      lamps.indices.push_back({base, base + 2, base + 3});
    }
    d.meshes.push_back(lamps);
  }
  d.camera.position = {0.0f, 1.2f, 4.0f};
  d.camera.look_at = {0.0f, 0.4f, 0.0f};
  d.camera.fov_y = 55.0f;
  d.camera.resolution = resolution;
  return d;
}

// The two-sided normal quantile z for the per-comparison significance 1 - (1 - family)^(1/n):
// n comparisons of which any fails with probability `family` when everything is right.
inline double sidak_z(int comparisons, double family) {
  const double per = -std::expm1(std::log1p(-family) / comparisons);
  return boost::math::quantile(boost::math::complement(boost::math::normal(), 0.5 * per));
}

// Pools bins (sorted by expected count) until each pool expects at least 5, and returns the
// p-value of Pearson's statistic with (pools - 1) degrees of freedom.
inline double chi_square_p_value(const std::vector<double>& observed, const std::vector<double>& expected,
                          double* statistic = nullptr, int* dof = nullptr) {
  std::vector<std::size_t> order(expected.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return expected[a] < expected[b]; });
  std::vector<std::pair<double, double>> pools;  // (observed, expected)
  double po = 0, pe = 0;
  for (std::size_t k : order) {
    po += observed[k];
    pe += expected[k];
    if (pe >= 5.0) {
      pools.emplace_back(po, pe);
      po = pe = 0;
    }
  }
  if (pe > 0 || po > 0) {
    if (pools.empty()) {
      pools.emplace_back(po, pe);
    } else {
      pools.back().first += po;
      pools.back().second += pe;
    }
  }
  double chi2 = 0;
  for (const auto& [o, e] : pools) chi2 += e > 0 ? (o - e) * (o - e) / e : (o > 0 ? 1e30 : 0.0);
  const int k = static_cast<int>(pools.size()) - 1;
  if (statistic) *statistic = chi2;
  if (dof) *dof = k;
  if (k < 1) return 1.0;
  return boost::math::gamma_q(0.5 * k, 0.5 * chi2);
}


// A light sampler's context at x with normal n, seen along n, reflecting by f (null: Lambertian).
inline dl::LightSampleContext context(const glm::vec3& x, const glm::vec3& n, const dl::Bsdf* f) {
  dl::LightSampleContext ctx;
  ctx.p = x;
  ctx.n = n;
  ctx.wo = n;
  ctx.bsdf = f;
  return ctx;
}

// At one shading point: the sampler's pmfs are probabilities summing to 1 (0 if nothing can be
// chosen), and each of `draws` choices (numbers from Rng(17, stream)) is a valid luminaire whose
// probability is its pmf, asked again and from pmfs().
inline void expect_choice_is_the_pmf(const dl::LightSampler& sampler, const dl::LightSampleContext& ctx,
                                     std::size_t lights, std::uint64_t stream, int draws,
                                     const std::string& what) {
  std::vector<float> pmf(lights);
  sampler.pmfs(ctx, pmf);
  double sum = 0;
  for (float p : pmf) {
    ASSERT_TRUE(std::isfinite(p) && p >= 0.0f && p <= 1.0f) << what;
    sum += double(p);
  }
  dl::Rng rng(17, stream);
  bool any = false;
  for (int j = 0; j < draws; ++j) {
    const auto chosen = sampler.sample(ctx, rng.uniform());
    if (!chosen) continue;
    any = true;
    ASSERT_LT(chosen->index, lights) << what;
    ASSERT_GT(chosen->p, 0.0f) << what;
    const float again = sampler.pmf(ctx, chosen->index);
    ASSERT_NEAR(chosen->p, again, 2e-6f * again) << what << ", luminaire " << chosen->index;
    ASSERT_EQ(again, pmf[chosen->index]) << what;
  }
  if (any) {
    ASSERT_NEAR(sum, 1.0, 2e-5) << what;
  } else {
    ASSERT_EQ(sum, 0.0) << what << ": nothing sampled, pmfs sum to " << sum;
  }
}

}  // namespace dltest
