// dl::PinholeCamera (camera.h): the conventions of docs/scene_format.md, on which the renderer,
// the reference-data gathering and renderers of their own agree.
#include <directlight/camera.h>
#include <directlight/render.h>
#include <directlight/scene.h>

#include <gtest/gtest.h>

#include <glm/glm.hpp>

#include <cmath>

namespace {

dl::Camera looking_down_minus_z(glm::ivec2 resolution, float fov_y) {
  dl::Camera c;
  c.position = {1.0f, 2.0f, 3.0f};
  c.look_at = {1.0f, 2.0f, -7.0f};
  c.up = {0.0f, 1.0f, 0.0f};
  c.fov_y = fov_y;
  c.resolution = resolution;
  return c;
}

void expect_near(const glm::vec3& a, const glm::vec3& b, float tolerance = 1e-6f) {
  EXPECT_NEAR(a.x, b.x, tolerance);
  EXPECT_NEAR(a.y, b.y, tolerance);
  EXPECT_NEAR(a.z, b.z, tolerance);
}

}  // namespace

TEST(PinholeCamera, FrameIsForwardRightUpWithRightForwardCrossUp) {
  dl::Camera c = looking_down_minus_z({64, 32}, 40.0f);
  c.up = {0.0f, 5.0f, 0.0f};  // any length: only its direction counts
  const dl::PinholeCamera camera(c);
  expect_near(camera.origin(), c.position);
  expect_near(camera.forward(), {0.0f, 0.0f, -1.0f});
  expect_near(camera.right(), glm::normalize(glm::cross(camera.forward(), c.up)));
  expect_near(camera.right(), {1.0f, 0.0f, 0.0f});
  expect_near(camera.up(), {0.0f, 1.0f, 0.0f});
  EXPECT_EQ(camera.width(), 64);
  EXPECT_EQ(camera.height(), 32);
}

TEST(PinholeCamera, RowZeroIsTheTopAndTheFieldOfViewIsVerticalAndFull) {
  const float fov_y = 60.0f;
  const dl::PinholeCamera camera(looking_down_minus_z({300, 100}, fov_y));
  expect_near(camera.direction(150.0f, 50.0f), camera.forward());  // the image centre
  const float tan_half = std::tan(glm::radians(0.5f * fov_y));
  // The top edge's middle is fov_y / 2 above the axis, the bottom edge's below it.
  const glm::vec3 top = camera.direction(150.0f, 0.0f), bottom = camera.direction(150.0f, 100.0f);
  EXPECT_NEAR(glm::dot(top, camera.up()) / glm::dot(top, camera.forward()), tan_half, 1e-5f);
  EXPECT_NEAR(glm::dot(bottom, camera.up()) / glm::dot(bottom, camera.forward()), -tan_half, 1e-5f);
  // The horizontal extent follows from the aspect ratio (square pixels); x grows to the right.
  const glm::vec3 left = camera.direction(0.0f, 50.0f), right = camera.direction(300.0f, 50.0f);
  EXPECT_NEAR(glm::dot(left, camera.right()) / glm::dot(left, camera.forward()), -3.0f * tan_half, 1e-5f);
  EXPECT_NEAR(glm::dot(right, camera.right()) / glm::dot(right, camera.forward()), 3.0f * tan_half, 1e-5f);
  // Every direction is a unit vector, the corners' too.
  for (const glm::vec3& d : {camera.direction(0.0f, 0.0f), camera.direction(300.0f, 100.0f),
                             camera.direction(17.25f, 83.5f)})
    EXPECT_NEAR(glm::length(d), 1.0f, 1e-6f);
}

// The renderer traces through the same camera: a lamp that fills the top half of the view
// lights the film's top rows alone (row 0 at the top), as the camera's own rays say.
TEST(PinholeCamera, TheRendersRowsAreTheCamerasOwn) {
  dl::SceneDescription d;
  d.camera = looking_down_minus_z({8, 8}, 40.0f);
  d.camera.position = {0.0f, 0.0f, 0.0f};
  d.camera.look_at = {0.0f, 0.0f, -1.0f};
  // A lamp facing the camera (+z) at z = -1 over y in [0.01, 10] and the whole width of the view.
  dl::TriangleMesh lamp;
  lamp.positions = {{-10, 0.01f, -1}, {10, 0.01f, -1}, {10, 10, -1}, {-10, 10, -1}};
  lamp.indices = {{0, 1, 2}, {0, 2, 3}};
  lamp.emission.radiance = glm::vec3(1.0f);
  d.meshes.push_back(lamp);
  const dl::Scene scene(d);
  dl::RenderOptions options;
  options.spp = 4;
  options.threads = 1;
  const dl::Film film = dl::render(scene, options);
  const dl::PinholeCamera camera(d.camera);
  for (int y = 0; y < film.height; ++y)
    for (int x = 0; x < film.width; ++x) {
      const bool lamp_seen = y < film.height / 2;
      EXPECT_EQ(film.at(x, y).x > 0.5f, lamp_seen) << "pixel (" << x << ", " << y << ")";
      // And the camera's own ray through the pixel's centre says the same.
      EXPECT_EQ(scene.intersect(dl::Ray{camera.origin(), camera.direction(x + 0.5f, y + 0.5f)})
                    .has_value(),
                lamp_seen);
    }
}
