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

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace dl {

struct DL_API ReferenceEntry {
  LuminaireFeatures features;
  double m1 = 0.0;  // mean of the luminance of luminaire i's estimator, >= 0
  double m2 = 0.0;  // mean of its square, >= m1^2
};

struct DL_API ReferencePoint {
  std::int32_t frame = 0;
  std::int32_t x = 0, y = 0;  // the pixel, row 0 at the top
};

// How the data was gathered: the estimator mode (whether the sun is in the union) and the
// densities behind the moments. A fit is only right for renders with the same.
struct DL_API ReferenceSettings {
  EstimatorMode mode = EstimatorMode::Union;
  TriangleSampling triangles = TriangleSampling::Spherical;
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

  std::size_t size() const { return points.size(); }
  std::span<const ReferenceEntry> record(std::size_t r) const {
    return {entries.data() + r * lights, lights};
  }
};

// Written whole or not at all (dl::write_file, file_io.h), as version 2. Throws dl::Error, also for
// a scene_hash that is neither empty nor 16 hex digits.
DL_API void write_reference_data(const std::string& path, const ReferenceData& data);
// Reads only a regular file, no further than its size (dl::read_file), of version 1 or 2. Checks
// everything: the magic and version, the sizes against the file's length, finite and
// non-negative numbers, m2 >= m1^2 (up to rounding), flags. Throws dl::Error naming the file, the
// record and what is wrong.
DL_API ReferenceData read_reference_data(const std::string& path);

}  // namespace dl
