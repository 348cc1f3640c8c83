// libFuzzer target: the JSON scene loader (dl::load_scene on a .json file, docs/scene_format.md).
// The input is the scene file; a shape's `file` may name mesh.obj, which exists beside it, so
// the loader's dispatch to an imported mesh is reached as well as its refusals.

#include "fuzz_support.h"

#include <directlight/scene_loader.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool mesh_written = [] {
    dl::fuzz::put_file("mesh.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    return true;
  }();
  (void)mesh_written;
  const auto file = dl::fuzz::put_file(
      "scene.json", {reinterpret_cast<const char*>(data), size});
  try {
    const dl::SceneDescription scene = dl::load_scene(file);
    dl::fuzz::check_scene(scene);
    dl::fuzz::check_frames(scene);
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
