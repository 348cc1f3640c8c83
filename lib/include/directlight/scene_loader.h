#pragma once
// Reading scene files: libdirectlight JSON (docs/scene_format.md), Wavefront OBJ/MTL and glTF 2.0
// (.gltf, .glb), chosen by extension. Every invalid input throws dl::Error naming the file, the
// element and the problem; nothing is guessed.

#include <directlight/export.h>
#include <directlight/scene_description.h>

#include <filesystem>

namespace dl {

DL_API SceneDescription load_scene(const std::filesystem::path& file);

}  // namespace dl
