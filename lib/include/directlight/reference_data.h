#pragma once
// Per-luminaire reference data, the "reference images" an alpha fit is made against (dlrender
// --reference-data writes it, dlfit reads it; the file layout is in docs/alpha_fitting.md).
//
// One record per sampled shading point (a pixel's first hit): for every luminaire i its features
// (alpha_model.h) and the first and second moments, m1_i and m2_i, of the luminance of luminaire
// i's own estimator with visibility, f Le cos V / p_i (Eq. 3 with one point of i's density),
// from `samples` samples. The union's one-sample estimator picks i with probability alpha_i and
// returns F_i / alpha_i, so its second moment at the point is sum_i m2_i / alpha_i and its
// variance that minus (sum_i m1_i)^2: the quantity dlfit minimizes over alpha's parameters.

#include <directlight/export.h>
#include <directlight/alpha_model.h>
#include <directlight/direct_lighting.h>
#include <directlight/luminaire.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace dl {

struct DL_API ReferenceEntry {
  LuminaireFeatures features;
  // The light tree's probability of choosing this luminaire once its deepest weighted lane is
  // reached (visibility_grid.h), in [0, 1]; 0 for the sun and in data without tree terms.
  float tree_below = 0.0f;
  double m1 = 0.0;  // mean of the luminance of luminaire i's estimator, >= 0
  double m2 = 0.0;  // mean of its square, >= m1^2
};

struct DL_API ReferencePoint {
  std::int32_t frame = 0;
  std::int32_t x = 0, y = 0;      // the pixel, row 0 at the top
  glm::vec3 position{0.0f};       // m, world space: the shading point (version 3; else 0)
};

// How the data was gathered: the estimator mode (whether the sun is in the union) and the
// densities behind the moments. A fit is only right for renders with the same.
struct DL_API ReferenceSettings {
  EstimatorMode mode = EstimatorMode::Union;
  TriangleSampling triangles = TriangleSampling::Auto;
  SphereSampling spheres = SphereSampling::SolidAngle;
  bool operator==(const ReferenceSettings&) const = default;
};
DL_API std::string to_string(const ReferenceSettings& s);  // "union, spherical, solid-angle"

struct DL_API ReferenceData {
  std::uint32_t lights = 0;          // luminaires per record
  std::uint64_t samples = 0;         // samples behind each moment
  // The scene's SceneDescription::source_hash (16 hex digits), so that a fit knows where it comes
  // from; empty: not recorded (version 1 files, data made by hand).
  std::string scene_hash;
  std::optional<ReferenceSettings> settings;  // none: not recorded (data made by hand)
  std::vector<ReferencePoint> points;
  std::vector<ReferenceEntry> entries;  // points.size() * lights, record-major

  // The light tree's terms, what a visibility fit needs (visibility_grid.h; version 3). No
  // positions: versions 1 and 2. tree_leaf_size 0 and no lanes: not recorded.
  bool has_positions = false;
  std::uint32_t tree_leaf_size = 0;
  std::vector<std::int32_t> lane_parent;  // per weighted lane: its parent lane, -1 at the root
  std::vector<std::int32_t> lane_of;      // per luminaire: its deepest weighted lane, -1: none
  // Per record, 1 + lanes: the sun's unweighted value (-1: none), then each lane's unweighted
  // importance (-1: impossible). Empty without lanes.
  std::vector<float> tree_terms;

  std::size_t size() const { return points.size(); }
  std::size_t lanes() const { return lane_parent.size(); }
  std::span<const ReferenceEntry> record(std::size_t r) const {
    return {entries.data() + r * lights, lights};
  }
  std::span<const float> terms(std::size_t r) const {
    return lane_of.empty() ? std::span<const float>() : std::span<const float>(tree_terms.data() + r * (1 + lanes()), 1 + lanes());
  }
};

// Written whole or not at all (dl::write_file, file_io.h), as version 3 (positions as recorded, 0
// without; tree terms if lane_of is set). Throws dl::Error, also for a scene_hash that is neither
// empty nor 16 hex digits and for tree terms of the wrong sizes.
DL_API void write_reference_data(const std::string& path, const ReferenceData& data);
// Reads only a regular file, no further than its size (dl::read_file), of version 1, 2 or 3. Checks
// everything: the magic and version, the sizes against the file's length, finite and
// non-negative numbers, m2 >= m1^2 (up to rounding), flags. Throws dl::Error naming the file, the
// record and what is wrong.
DL_API ReferenceData read_reference_data(const std::string& path);

}  // namespace dl
