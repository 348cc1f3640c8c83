// Rendering and image output: determinism across thread counts, luminaires seen directly, a pixel
// against Lambert's formula within the render's own confidence bound, EXR/PNG files read back.

#include <directlight/camera.h>
#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/image_io.h>
#include <directlight/render.h>
#include <directlight/scene.h>

#include <OpenImageIO/imagebuf.h>

#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

namespace {

namespace fs = std::filesystem;

dl::TriangleMesh quad(const glm::vec3& c, const glm::vec3& e1, const glm::vec3& e2) {
  dl::TriangleMesh m;
  m.positions = {c, c + e1, c + e1 + e2, c + e2};
  m.indices = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// A floor under a square luminaire facing down, seen from above at an angle.
dl::SceneDescription floor_and_light(int w, int h) {
  dl::SceneDescription d;
  d.materials.push_back({"white", glm::vec3(0.8f), glm::vec3(0.0f), 0.0f});
  d.materials.push_back({"black", glm::vec3(0.0f), glm::vec3(0.0f), 0.0f});
  dl::TriangleMesh floor = quad({-2, 0, -2}, {0, 0, 4}, {4, 0, 0});
  floor.material = 0;
  d.meshes.push_back(floor);
  dl::TriangleMesh light = quad({-0.5f, 1.0f, -0.5f}, {1, 0, 0}, {0, 0, 1});
  light.emission.radiance = {10.0f, 5.0f, 2.0f};
  light.material = 1;
  d.meshes.push_back(light);
  d.camera.position = {0.0f, 2.5f, 3.0f};
  d.camera.look_at = {0.0f, 0.0f, 0.0f};
  d.camera.resolution = {w, h};
  return d;
}

fs::path temp_dir(const std::string& name) { return dltest::temp_dir("render_test", name); }

TEST(Render, SameImageAtAnyThreadCount) {
  const dl::Scene scene(floor_and_light(48, 32));
  dl::RenderOptions o;
  o.spp = 4;
  o.seed = 9;
  o.threads = 1;
  const dl::Film a = dl::render(scene, o);
  o.threads = 2;
  const dl::Film b = dl::render(scene, o);
  o.threads = 7;
  const dl::Film c = dl::render(scene, o);
  ASSERT_EQ(a.mean.size(), 48u * 32u);
  EXPECT_TRUE(a.mean == b.mean);
  EXPECT_TRUE(a.mean == c.mean);
  EXPECT_TRUE(a.mean_variance == c.mean_variance);
  o.seed = 10;
  EXPECT_FALSE(a.mean == dl::render(scene, o).mean);  // the seed matters
}

// The render loop's batches (many samples' numbers at once, their rays in streams) give each
// pixel the mean of its samples' estimates taken one at a time with the public API, to the bit:
// 42 spp, so that batches of 64 samples span pixels and leave groups of fewer than four camera
// rays (render.cpp traces four in SIMD lanes), on triangles, spheres and a sun, in every mode,
// with one and two shadow rays per viewing ray, with both samplers.
TEST(Render, PixelsAreTheMeanOfEachSamplesOwnEstimate) {
  for (const char* file : {"cornell2.json", "spheres.json", "sunroom.json"}) {
    const dl::Scene scene(dltest::paper_scene(file, {6, 4}));
    const dl::PinholeCamera camera(scene.camera());
    for (const dl::EstimatorMode mode : {dl::EstimatorMode::PerLight, dl::EstimatorMode::Union,
                                         dl::EstimatorMode::SunPlusUnion})
      for (const int rays_k : {1, 2})
        for (const dl::SamplerType type : {dl::SamplerType::Sobol, dl::SamplerType::Independent}) {
          dl::RenderOptions o;
          o.spp = 42;
          o.seed = 5;
          o.sampler = type;
          o.threads = 2;
          o.emitted = false;
          o.estimator.mode = mode;
          o.estimator.shadow_rays = rays_k;
          const dl::Film film = dl::render(scene, o);
          const dl::DirectLighting direct(scene, o.estimator);
          // Per-light pairs the jitter with the luminaires' points from 32 spp (render.cpp).
          const bool paired = mode == dl::EstimatorMode::PerLight;
          for (int y = 0; y < camera.height(); ++y)
            for (int x = 0; x < camera.width(); ++x) {
              const std::size_t pixel = std::size_t(y) * camera.width() + x;
              glm::dvec3 sum(0.0);
              for (int k = 0; k < o.spp; ++k) {
                dl::Sampler s(type, o.seed);
                s.start_pixel_sample(pixel, static_cast<std::uint32_t>(k));
                const glm::vec2 j = paired ? s.get2d_paired_first() : s.get2d();
                const glm::vec3 dir = camera.direction(static_cast<float>(x) + j.x, static_cast<float>(y) + j.y);
                const std::optional<dl::SurfaceHit> hit = scene.intersect(dl::Ray{camera.origin(), dir});
                if (!hit) continue;
                const dl::ShadingPoint sp{hit->point, glm::dot(hit->normal, dir) <= 0.0f ? hit->normal : -hit->normal,
                                          -dir, hit->bsdf};
                std::uint64_t rays = 0;
                sum += glm::dvec3(direct.estimate(sp, s, rays));
              }
              EXPECT_EQ(film.mean[pixel], glm::vec3(sum / double(o.spp)))
                  << file << ", " << to_string(mode) << ", K " << rays_k << ", " << to_string(type) << ", pixel " << x << ", " << y;
            }
        }
  }
}

TEST(Render, LuminaireSeenDirectlyShowsItsRadiance) {
  dl::SceneDescription d = floor_and_light(9, 9);
  d.camera.position = {0.0f, 0.0f, 0.0f};  // below the light, looking straight up at its front
  d.camera.look_at = {0.0f, 1.0f, 0.0f};
  d.camera.up = {0.0f, 0.0f, -1.0f};
  d.camera.fov_y = 10.0f;
  d.meshes.erase(d.meshes.begin());  // no floor
  const dl::Scene scene(d);
  dl::RenderOptions o;
  o.spp = 2;
  dl::RenderStats stats;
  const dl::Film f = dl::render(scene, o, &stats);
  const glm::vec3 centre = f.at(4, 4);
  EXPECT_FLOAT_EQ(centre.x, 10.0f);
  EXPECT_FLOAT_EQ(centre.y, 5.0f);
  EXPECT_FLOAT_EQ(centre.z, 2.0f);
  EXPECT_EQ(stats.camera_rays, 9u * 9u * 2u);

  d.camera.position = {0.0f, 2.0f, 0.0f};  // above it: a one-sided luminaire's back is black
  d.camera.look_at = {0.0f, 0.0f, 0.0f};
  const dl::Film back = dl::render(dl::Scene(d), o);
  EXPECT_EQ(back.at(4, 4), glm::vec3(0.0f));
}

// The pixel at the image centre of a narrow view is the floor point the centre ray hits:
// L = albedo / pi * E, with E from Lambert's formula, within 4 standard errors of the render.
TEST(Render, CentrePixelMatchesLambertsFormula) {
  dl::SceneDescription d = floor_and_light(5, 5);
  d.camera.position = {0.3f, 3.0f, 2.0f};
  d.camera.look_at = {0.3f, 0.0f, 0.2f};
  d.camera.fov_y = 0.01f;
  const dl::Scene scene(d);
  dl::RenderOptions o;
  o.spp = 4000;
  const dl::Film f = dl::render(scene, o);
  const glm::dvec3 x{0.3, 0.0, 0.2};
  const glm::dvec3 polygon[4] = {{-0.5, 1, -0.5}, {0.5, 1, -0.5}, {0.5, 1, 0.5}, {-0.5, 1, 0.5}};
  double sum = 0;
  for (int i = 0; i < 4; ++i) {
    const glm::dvec3 a = glm::normalize(polygon[i] - x), b = glm::normalize(polygon[(i + 1) % 4] - x);
    sum += std::acos(glm::dot(a, b)) * glm::normalize(glm::cross(a, b)).y;
  }
  const double E = 0.5 * 10.0 * std::abs(sum);
  const double expected = 0.8 / std::numbers::pi * E;
  const double se = std::sqrt(f.mean_variance[12].x);
  EXPECT_GT(se, 0.0);
  EXPECT_NEAR(f.at(2, 2).x, expected, 4 * se + 1e-4 * expected);
}

TEST(ImageIo, ExrRoundTripsWithMetadata) {
  const dl::Scene scene(floor_and_light(16, 8));
  dl::RenderOptions o;
  o.spp = 2;
  const dl::Film f = dl::render(scene, o);
  const fs::path dir = temp_dir("exr");
  const fs::path file = dir / "out.exr";
  dl::ImageMetadata meta;
  meta.ints = {{"dl:spp", 2}};
  meta.strings = {{"dl:mode", "per-light"}};
  dl::write_image(file, f, meta);

  OIIO::ImageBuf in(file.string());
  ASSERT_TRUE(in.read(0, 0, true, OIIO::TypeDesc::FLOAT)) << in.geterror();
  EXPECT_EQ(in.spec().width, 16);
  EXPECT_EQ(in.spec().height, 8);
  EXPECT_EQ(in.spec().nchannels, 3);
  EXPECT_EQ(in.spec().get_int_attribute("dl:spp"), 2);
  EXPECT_EQ(in.spec().get_string_attribute("dl:mode"), "per-light");
  EXPECT_EQ(in.spec().get_string_attribute("compression"), "zip");
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x)
      for (int c = 0; c < 3; ++c) EXPECT_EQ(in.getchannel(x, y, 0, c), f.at(x, y)[c]);
  // Only the final file is left: the temporary one was renamed.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(ImageIo, PngIsSrgbEncoded) {
  dl::Film f;
  f.width = 2;
  f.height = 1;
  f.mean = {glm::vec3(0.0f), glm::vec3(0.2140f)};  // sRGB(0.214) = 0.5
  f.mean_variance.assign(2, glm::vec3(0.0f));
  const fs::path file = temp_dir("png") / "out.png";
  dl::write_image(file, f);
  OIIO::ImageBuf in(file.string());
  ASSERT_TRUE(in.read(0, 0, true, OIIO::TypeDesc::FLOAT)) << in.geterror();
  EXPECT_EQ(in.nativespec().format, OIIO::TypeDesc::UINT8);
  EXPECT_NEAR(in.getchannel(0, 0, 0, 0), 0.0f, 1e-6f);
  EXPECT_NEAR(in.getchannel(1, 0, 0, 0), 0.5f, 1.0f / 255.0f);
}

TEST(ImageIo, FailuresNameTheFileAndLeaveNothing) {
  dl::Film f;
  f.width = f.height = 1;
  f.mean = {glm::vec3(1.0f)};
  f.mean_variance = {glm::vec3(0.0f)};
  const fs::path dir = temp_dir("fail");
  try {
    dl::write_image(dir / "missing" / "out.exr", f);
    FAIL() << "no error for a missing folder";
  } catch (const dl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  try {
    dl::write_image(dir / "out.bmp", f);
    FAIL() << "no error for an unknown extension";
  } catch (const dl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("out.bmp"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
