#pragma once
// What the fuzz targets share: the input written as files in a private temporary folder (the
// readers take paths, and the scene readers resolve further files beside their own), and the
// oracles a reader must satisfy beyond "no crash, no sanitizer report": it returns or throws
// dl::Error and nothing else, its message is one short line, and what it returns is usable.

#include <directlight/animation.h>
#include <directlight/error.h>
#include <directlight/scene_description.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace dl::fuzz {

// A folder of its own for this process, made once and removed at exit.
inline const std::filesystem::path& work_folder() {
  static const std::filesystem::path folder = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "dl-fuzz-XXXXXX").string();
    if (!::mkdtemp(pattern.data())) std::abort();
    std::atexit([] { std::filesystem::remove_all(work_folder()); });
    return std::filesystem::path(pattern);
  }();
  return folder;
}

// Writes `bytes` to `name` in the work folder, replacing what a previous input left there.
inline std::filesystem::path put_file(const std::string& name, std::string_view bytes) {
  const std::filesystem::path file = work_folder() / name;
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out.flush()) std::abort();  // the fuzzer's own disk: nothing to learn from the input
  return file;
}

// The inputs of the scene readers that name a second file (an OBJ its MTL, a glTF its buffer)
// carry both: the main file, then a line "%%FILE%%", then the second file's bytes. Without the
// line the input is all main file and the second file does not exist.
inline constexpr std::string_view kSeparator = "\n%%FILE%%\n";

inline void put_files(std::string_view input, const std::string& main_name,
                      const std::string& side_name) {
  const std::size_t cut = input.find(kSeparator);
  put_file(main_name, input.substr(0, cut));
  if (cut == std::string_view::npos) std::filesystem::remove(work_folder() / side_name);
  else put_file(side_name, input.substr(cut + kSeparator.size()));
}

// A reader's message is shown as one "tool: error: ..." line: it must not be empty, break the
// line or echo the input at length (input_checks.h cuts echoed text to a few hundred bytes).
inline void check_message(const dl::Error& e) {
  const std::string_view what = e.what();
  if (what.empty() || what.find('\n') != std::string_view::npos || what.size() > 4096) {
    std::fprintf(stderr, "bad error message (%zu bytes): %.*s\n", what.size(),
                 static_cast<int>(what.size() > 4096 ? 4096 : what.size()), what.data());
    std::abort();
  }
}

[[noreturn]] inline void broken(const char* what) {
  std::fprintf(stderr, "loaded scene is unusable: %s\n", what);
  std::abort();
}

inline bool finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// What a renderer indexes without checking must be in range in a scene that loaded.
inline void check_scene(const SceneDescription& scene) {
  const auto material_ok = [&](int m) {
    return m >= -1 && m < static_cast<int>(scene.materials.size());
  };
  for (const TriangleMesh& mesh : scene.meshes) {
    if (!material_ok(mesh.material)) broken("a mesh's material index is out of range");
    for (const glm::vec3& p : mesh.positions)
      if (!finite(p)) broken("a mesh position is not finite");
    for (const glm::uvec3& t : mesh.indices)
      for (int c = 0; c < 3; ++c)
        if (t[c] >= mesh.positions.size()) broken("a triangle index is out of range");
  }
  for (const Sphere& sphere : scene.spheres) {
    if (!material_ok(sphere.material)) broken("a sphere's material index is out of range");
    if (!finite(sphere.center) || !(sphere.radius > 0.0f) || !std::isfinite(sphere.radius))
      broken("a sphere's centre or radius is not finite and positive");
  }
}

// A loaded scene is then placed at its first and last frame, as dlrender does: at_frame checks
// cameras, tracks and node animations, and may refuse with dl::Error.
inline void check_frames(const SceneDescription& scene) {
  try {
    const auto [first, last] = frame_range(scene);
    for (const int frame : {first, last}) check_scene(at_frame(scene, frame));
  } catch (const dl::Error& e) {
    check_message(e);
  }
}

}  // namespace dl::fuzz
