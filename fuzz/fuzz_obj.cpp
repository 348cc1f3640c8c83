// libFuzzer target: the Wavefront OBJ/MTL importer, through dl::load_scene on a .obj file. The
// input is scene.obj, optionally followed by "%%FILE%%" and scene.mtl (fuzz_support.h); the
// seeds' OBJ files name that MTL with `mtllib scene.mtl`.

#include "fuzz_support.h"

#include <directlight/scene_loader.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  dl::fuzz::put_files({reinterpret_cast<const char*>(data), size}, "scene.obj", "scene.mtl");
  try {
    const dl::SceneDescription scene = dl::load_scene(dl::fuzz::work_folder() / "scene.obj");
    dl::fuzz::check_scene(scene);
    dl::fuzz::check_frames(scene);
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
