#pragma once
// Checks shared by every reader of scene input (the JSON loader, the OBJ and glTF importers) and
// by what turns a description into a traceable frame (at_frame, Scene): files are read only if
// they are regular and of a bounded size, paths stay inside their folder with symlinks resolved,
// JSON has a bounded depth and unique keys, echoed text is cut and escaped, and cameras, suns and
// geometry stay within the bounds that Embree and float arithmetic can trace. Inline, so that the
// importers' tests, which compile the importers' sources themselves, link without the library.

#include <directlight/error.h>
#include <directlight/scene_description.h>

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace dl::detail {

// --- Bounds ---

// Embree asserts (aborts) on a ray whose origin or direction has a component beyond FLT_LARGE =
// 1.844e18 (embree3 common/math/constants.h, RayK::valid). A shadow ray starts on one surface and
// points at another, so its direction reaches twice the largest coordinate: a bound of 1e17 on
// every coordinate (vertices, sphere extents, the camera) stays a factor of 9 below it.
inline constexpr float kMaxCoordinate = 1e17f;
// Radiance and irradiance per channel (W sr^-1 m^-2, W m^-2). A pixel sample is radiance times
// factors of order 1 to 1e3 (reflectance, cosines over pdfs) and the film keeps its square: 1e15
// keeps that square (1e36) inside float. Real scenes stay below 1e10 (the sun's disc is 2e7).
inline constexpr float kMaxRadiance = 1e15f;
// The total emitted power of a frame's luminaires (W): the light samplers sum and weigh powers in
// float, and 1e30 leaves 8 decades below FLT_MAX for those products.
inline constexpr double kMaxPower = 1e30;
// A sun disc smaller than this (degrees) has sin^2 of its half angle near float's underflow and
// a radiance near overflow (1e-20 gave NaN pixels); 0 is the delta direction to use instead.
inline constexpr float kMinSunDiameter = 1e-3f;
// Nesting of JSON (scenes, glTF): tinygltf parses values recursively (20,000 levels overflowed
// the stack); no scene needs more than a dozen.
inline constexpr int kMaxJsonDepth = 256;
// Files read whole: a JSON scene, and meshes (OBJ, MTL, glTF, GLB, buffers).
inline constexpr std::uintmax_t kMaxSceneFileBytes = std::uintmax_t{256} << 20;
inline constexpr std::uintmax_t kMaxMeshFileBytes = std::uintmax_t{2} << 30;

// --- Messages ---

// A file's path as the prefix of messages: longer than excerpt's default, as paths are.
inline std::string file_label(const std::filesystem::path& file) {
  return excerpt(file.string(), 240);
}

inline std::string number_text(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

inline std::string vec3_text(const glm::vec3& v) {
  return "(" + number_text(v.x) + ", " + number_text(v.y) + ", " + number_text(v.z) + ")";
}

// --- Files ---

// What a file that is not a regular one is, for messages.
inline const char* file_type(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// Reads a whole regular file of at most `max_bytes` into `bytes` (std::string or a vector of
// bytes); false, with the reason in `problem`, otherwise. stat comes before open, as opening a
// FIFO blocks and /dev/zero never ends; the file is then opened non-blocking and checked again,
// in case it was replaced between the two.
template <typename Bytes>
bool read_regular_file(const std::filesystem::path& file, std::uintmax_t max_bytes, Bytes* bytes,
                       std::string* problem) {
  struct stat st {};
  const auto refuse = [&](const std::string& why) {
    *problem = why;
    return false;
  };
  if (::stat(file.c_str(), &st) != 0) return refuse(std::string("cannot open file (") + std::strerror(errno) + ")");
  if (!S_ISREG(st.st_mode))
    return refuse(std::string("cannot open file (is ") + file_type(st.st_mode) + ", not a regular file)");
  const auto too_large = [&](std::uintmax_t size) {
    return refuse("the file has " + std::to_string(size) + " bytes, more than the limit of " +
                  std::to_string(max_bytes));
  };
  if (static_cast<std::uintmax_t>(st.st_size) > max_bytes) return too_large(static_cast<std::uintmax_t>(st.st_size));
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return refuse(std::string("cannot open file (") + std::strerror(errno) + ")");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) return refuse("cannot open file (not a regular file)");
  const auto size = static_cast<std::uintmax_t>(st.st_size);
  if (size > max_bytes) return too_large(size);
  bytes->resize(static_cast<std::size_t>(size));
  std::size_t done = 0;
  while (done < bytes->size()) {
    const ssize_t n = ::read(fd, reinterpret_cast<char*>(bytes->data()) + done, bytes->size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return refuse(n < 0 ? std::string("cannot read file (") + std::strerror(errno) + ")"
                                     : std::string("cannot read file (it became shorter)"));
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// Where `relative`, a path a file names, leads from `folder`, with symlinks resolved; "" in the
// return value and the path in *out if it is inside `folder` (resolved too) and is a regular
// file, else the problem (`folder_name` words the folder, e.g. "the scene folder"), with
// *missing set if the only problem is that the file does not exist. The same rule for every
// path a scene names: a JSON shape's file, an OBJ's mtllib, a glTF's URIs.
inline std::string locate_inside(const std::filesystem::path& folder, const std::string& relative,
                                 const char* folder_name, std::filesystem::path* out,
                                 bool* missing = nullptr) {
  namespace fs = std::filesystem;
  const std::string shown = "'" + excerpt(relative) + "'";
  if (relative.empty()) return "is empty";
  if (relative.find('\0') != std::string::npos) return "path " + shown + " contains a NUL character";
  const fs::path rel(relative);
  if (rel.has_root_name() || rel.has_root_directory())
    return "absolute path " + shown + " leaves " + folder_name;
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(fs::absolute(folder, ec), ec);
  if (ec) return "the folder of path " + shown + " cannot be resolved (" + ec.message() + ")";
  const fs::path full = fs::weakly_canonical(base / rel, ec);
  if (ec) return "path " + shown + " cannot be resolved (" + ec.message() + ")";
  const auto [f, p] = std::mismatch(base.begin(), base.end(), full.begin(), full.end());
  if (f != base.end()) return "path " + shown + " leaves " + folder_name;
  struct stat st {};
  if (::stat(full.c_str(), &st) != 0) {
    if (errno == ENOENT) {
      if (missing) *missing = true;
      return "file " + shown + " does not exist";
    }
    return "path " + shown + ": " + std::strerror(errno);
  }
  if (!S_ISREG(st.st_mode)) return "path " + shown + " is not a regular file";
  *out = full;
  return "";
}

// --- JSON ---

// Parses JSON text, refusing nesting deeper than kMaxJsonDepth and duplicate keys (nlohmann keeps
// the last one without a word: a second "shapes": [] emptied the scene). Throws
// Error("LABEL: ...").
inline nlohmann::json parse_json(std::string_view text, const std::string& label) {
  using Event = nlohmann::json::parse_event_t;
  std::vector<std::set<std::string, std::less<>>> keys;  // of each object being read
  const auto check = [&](int depth, Event event, nlohmann::json& parsed) {
    if (event == Event::object_start || event == Event::array_start) {
      if (depth >= kMaxJsonDepth)
        throw Error(label + ": JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      if (event == Event::object_start) keys.emplace_back();
    } else if (event == Event::object_end) {
      keys.pop_back();
    } else if (event == Event::key) {
      const auto& key = parsed.get_ref<const std::string&>();
      if (!keys.back().insert(key).second)
        throw Error(label + ": duplicate key '" + excerpt(key) + "' (each key may appear once in an object)");
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text.begin(), text.end(), check);
  } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range.406 for 1e999
    throw Error(label + ": invalid JSON: " + excerpt(e.what(), 200));
  }
}

// --- What can be traced ---

// What is wrong with a camera for tracing, as the element and the problem; nothing if it is fine.
struct Problem {
  std::string element;
  std::string what;
};

inline bool within_bounds(const glm::vec3& v) {
  for (int c = 0; c < 3; ++c)
    if (!(std::abs(v[c]) <= kMaxCoordinate)) return false;  // also false for NaN
  return true;
}

inline std::optional<Problem> camera_problem(const Camera& c) {
  const auto bounded = [](const glm::vec3& v) -> std::string {
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) return vec3_text(v) + " is not finite";
    if (!within_bounds(v))
      return vec3_text(v) + " lies outside the traceable bound of +-" + number_text(kMaxCoordinate);
    return "";
  };
  if (std::string p = bounded(c.position); !p.empty()) return Problem{"camera.position", p};
  if (std::string p = bounded(c.look_at); !p.empty()) return Problem{"camera.look_at", p};
  if (std::string p = bounded(c.up); !p.empty()) return Problem{"camera.up", p};
  if (!(c.fov_y > 0.0f && c.fov_y < 180.0f))
    return Problem{"camera.fov_y", number_text(c.fov_y) + " must be in (0, 180) degrees"};
  // As the renderer computes it, in float: a look_at one ulp off a far position is still apart.
  const glm::vec3 forward = c.look_at - c.position;
  if (forward == glm::vec3(0.0f)) return Problem{"camera.look_at", "equals camera.position"};
  const glm::dvec3 f(forward), u(c.up);
  if (!(glm::length(glm::cross(f, u)) > 1e-6 * glm::length(f) * glm::length(u)))
    return Problem{"camera.up", "is zero or parallel to the viewing direction"};
  for (int i = 0; i < 2; ++i)
    if (c.resolution[i] < 1 || c.resolution[i] > 16384)
      return Problem{"camera.resolution", std::to_string(c.resolution[i]) + " must be in [1, 16384]"};
  return std::nullopt;
}

// What is wrong with radiance or irradiance per channel ("" if nothing).
inline std::string radiance_problem(const glm::vec3& v) {
  for (int c = 0; c < 3; ++c) {
    if (!std::isfinite(v[c])) return vec3_text(v) + " is not finite";
    if (v[c] < 0.0f) return vec3_text(v) + " must not be negative";
    if (v[c] > kMaxRadiance)
      return vec3_text(v) + " exceeds the limit of " + number_text(kMaxRadiance) + " per channel";
  }
  return "";
}

// The radiance of a sun's disc: irradiance / (pi sin^2(half angle)); the irradiance for a delta
// sun. In double, so that the check sees an overflow rather than an Inf.
inline glm::dvec3 sun_radiance(const Sun& sun) {
  if (sun.angular_diameter == 0.0f) return glm::dvec3(sun.irradiance);
  const double half = 0.5 * static_cast<double>(sun.angular_diameter) * 3.14159265358979323846 / 180.0;
  return glm::dvec3(sun.irradiance) / (3.14159265358979323846 * std::sin(half) * std::sin(half));
}

inline std::optional<Problem> sun_problem(const Sun& sun) {
  const glm::vec3& d = sun.direction;
  if (!std::isfinite(d.x) || !std::isfinite(d.y) || !std::isfinite(d.z) || !(glm::length(d) > 0.0f))
    return Problem{"sun.direction", vec3_text(d) + " is zero or not finite"};
  if (!(sun.angular_diameter == 0.0f ||
        (sun.angular_diameter >= kMinSunDiameter && sun.angular_diameter < 180.0f)))
    return Problem{"sun.angular_diameter",
                   number_text(sun.angular_diameter) + " must be 0 (a delta direction) or in [" +
                       number_text(kMinSunDiameter) + ", 180) degrees"};
  if (std::string p = radiance_problem(sun.irradiance); !p.empty()) return Problem{"sun.irradiance", p};
  const glm::dvec3 radiance = sun_radiance(sun);
  for (int c = 0; c < 3; ++c)
    if (!(radiance[c] <= double{kMaxRadiance}))
      return Problem{"sun.irradiance",
                     vec3_text(sun.irradiance) + " over a disc of " + number_text(sun.angular_diameter) +
                         " degrees is a radiance of " + number_text(radiance[c]) +
                         ", above the limit of " + number_text(kMaxRadiance)};
  return std::nullopt;
}

// Where a mesh's world-space positions (under its transform) or a sphere's extent leave the
// traceable bounds; "" if they do not.
inline std::string placement_problem(const std::vector<glm::vec3>& world_positions) {
  for (const glm::vec3& p : world_positions)
    if (!within_bounds(p))
      return "a vertex lies at " + vec3_text(p) + ", outside the traceable bound of +-" +
             number_text(kMaxCoordinate) + " (after its transform)";
  return "";
}

inline std::string placement_problem(const glm::vec3& center, float radius) {
  const glm::vec3 reach = glm::abs(center) + glm::vec3(radius);
  if (!within_bounds(reach) || !std::isfinite(radius))
    return "the sphere at " + vec3_text(center) + " of radius " + number_text(radius) +
           " reaches outside the traceable bound of +-" + number_text(kMaxCoordinate) +
           " (after its transform)";
  return "";
}

}  // namespace dl::detail
