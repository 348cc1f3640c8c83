#pragma once
// What the statistical test suites share (estimator_test, alpha_model_test): the paper scenes at
// a chosen resolution, surface points from them, and the Sidak-corrected bound of a suite.

#include <directlight/rng.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include <boost/math/distributions/normal.hpp>

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace dltest {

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
  const dl::Camera& c = scene.camera();
  const glm::vec3 forward = glm::normalize(c.look_at - c.position);
  const glm::vec3 right = glm::normalize(glm::cross(forward, c.up));
  const glm::vec3 up = glm::cross(right, forward);
  const float t = std::tan(glm::radians(0.5f * c.fov_y));
  const float aspect = float(c.resolution.x) / float(c.resolution.y);
  std::vector<std::pair<glm::vec3, glm::vec3>> points;
  dl::Rng rng(seed, 0);
  for (int y = 0; y < c.resolution.y; ++y)
    for (int x = 0; x < c.resolution.x; ++x) {
      const float sx = (2.0f * (x + 0.5f) / float(c.resolution.x) - 1.0f) * t * aspect;
      const float sy = (1.0f - 2.0f * (y + 0.5f) / float(c.resolution.y)) * t;
      const glm::vec3 dir = glm::normalize(forward + sx * right + sy * up);
      const auto hit = scene.intersect({c.position, dir});
      if (!hit) continue;
      points.push_back({hit->point, glm::dot(hit->normal, dir) <= 0 ? hit->normal : -hit->normal});
      const float z = 1.0f - 2.0f * rng.uniform(), phi = 6.2831853f * rng.uniform();
      const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
      points.push_back({hit->point, {r * std::cos(phi), z, r * std::sin(phi)}});
    }
  return points;
}

// The two-sided normal quantile z for the per-comparison significance 1 - (1 - family)^(1/n):
// n comparisons of which any fails with probability `family` when everything is right.
inline double sidak_z(int comparisons, double family) {
  const double per = -std::expm1(std::log1p(-family) / comparisons);
  return boost::math::quantile(boost::math::complement(boost::math::normal(), 0.5 * per));
}

}  // namespace dltest
