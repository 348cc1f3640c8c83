// libFuzzer target: the glTF 2.0 importer, through dl::load_scene. An input that starts with the
// GLB magic "glTF" is scene.glb, any other scene.gltf; either may be followed by "%%FILE%%" and
// the bytes of scene.bin, the external buffer some seeds name (fuzz_support.h).

#include "fuzz_support.h"

#include <directlight/scene_loader.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::string name = input.starts_with("glTF") ? "scene.glb" : "scene.gltf";
  dl::fuzz::put_files(input, name, "scene.bin");
  try {
    const dl::SceneDescription scene = dl::load_scene(dl::fuzz::work_folder() / name);
    dl::fuzz::check_scene(scene);
    dl::fuzz::check_frames(scene);
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
