// Links directlight::core alone (or pkg-config's directlight-core): a scene built in code, no
// loader, rendered at a few pixels, and the library's camera checked against the render.
#include <directlight/camera.h>
#include <directlight/error.h>
#include <directlight/film.h>
#include <directlight/render.h>
#include <directlight/scene.h>
#include <directlight/scene_description.h>

#include <cstdio>

namespace {

// Two triangles spanning the parallelogram at `corner` with sides `a` and `b`, facing a x b.
dl::TriangleMesh quad(glm::vec3 corner, glm::vec3 a, glm::vec3 b) {
  dl::TriangleMesh m;
  m.positions = {corner, corner + a, corner + a + b, corner + b};
  m.indices = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

}  // namespace

int main() {
  try {
    dl::SceneDescription d;
    d.materials.push_back({"white", glm::vec3(0.8f), glm::vec3(0.0f), 0.0f});
    dl::TriangleMesh floor = quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0});
    floor.material = 0;
    d.meshes.push_back(floor);
    dl::TriangleMesh lamp = quad({-0.5f, 1.0f, -0.5f}, {1, 0, 0}, {0, 0, 1});  // faces down
    lamp.emission.radiance = glm::vec3(10.0f);
    d.meshes.push_back(lamp);
    d.camera.position = {0.0f, 0.5f, 3.0f};
    d.camera.look_at = {0.0f, 0.0f, 0.0f};
    d.camera.resolution = {6, 4};

    const dl::Scene scene(d);
    dl::RenderOptions options;
    options.spp = 4;
    options.threads = 1;
    const dl::Film film = dl::render(scene, options);
    // The camera looks down at the floor under the lamp: its centre ray hits the floor near the
    // origin, and every pixel of the lower half sees the lit floor.
    const dl::PinholeCamera camera(d.camera);
    const auto hit = scene.intersect(dl::Ray{camera.origin(), camera.direction(3.0f, 2.0f)});
    if (!hit || glm::length(hit->point) > 1e-3f) {
      std::fprintf(stderr, "consumer_core: the centre ray does not hit the floor at the origin\n");
      return 1;
    }
    for (int y = 2; y < film.height; ++y)
      for (int x = 0; x < film.width; ++x)
        if (!(film.at(x, y).x > 0.0f)) {
          std::fprintf(stderr, "consumer_core: pixel (%d, %d) is dark\n", x, y);
          return 1;
        }
    std::printf("consumer_core: %zu luminaires, %dx%d pixels lit below the horizon\n",
                scene.lights().size(), film.width, film.height);
    return 0;
  } catch (const dl::Error& e) {
    std::fprintf(stderr, "consumer_core: %s\n", e.what());
    return 1;
  }
}
