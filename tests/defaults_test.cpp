// The same defaults everywhere: a Scene and a render built by the library with nothing set render
// the image dlrender renders with nothing set (bit for bit, through the EXR it writes), and the
// EXR's dl: settings are the library's RenderSettings::settings() of those defaults.
#include <directlight/animation.h>
#include <directlight/render.h>
#include <directlight/render_settings.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include <OpenImageIO/imagebuf.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

namespace fs = std::filesystem;

TEST(Defaults, LibraryRendersWhatDlrenderRenders) {
  // spheres.json has triangles and spheres (both densities' defaults matter); the resolution is
  // the one setting both sides are given, to keep the test small.
  const fs::path scene = fs::path(DL_SOURCE_DIR) / "scenes" / "spheres.json";
  const fs::path out = fs::temp_directory_path() / ("dl_defaults_" + std::to_string(::getpid()) + ".exr");
  const std::string command = std::string(DLRENDER) + " '" + scene.string() + "' -q --resolution 40x30 -o '" +
                              out.string() + "'";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;

  dl::SceneDescription d = dl::load_scene(scene);
  d.camera.resolution = {40, 30};
  const dl::Film film = dl::render(dl::Scene(dl::at_frame(d, 1)), dl::RenderOptions{});

  OIIO::ImageBuf image(out.string());
  ASSERT_TRUE(image.read(0, 0, true, OIIO::TypeDesc::FLOAT)) << image.geterror();
  ASSERT_EQ(image.spec().width, film.width);
  ASSERT_EQ(image.spec().height, film.height);
  int differ = 0;
  for (int y = 0; y < film.height; ++y)
    for (int x = 0; x < film.width; ++x)
      for (int c = 0; c < 3; ++c) differ += image.getchannel(x, y, 0, c) != film.at(x, y)[c];
  EXPECT_EQ(differ, 0) << "of " << 3 * film.width * film.height << " pixel channels";

  // The metadata is the default settings, each as dl:NAME with its type.
  const dl::Scene built(dl::at_frame(d, 1));
  const auto named = dl::settings(dl::RenderSettings{}, built.lights());
  ASSERT_EQ(named.front().first, "spp");
  for (const auto& [name, value] : named) {
    const std::string key = "dl:" + name;
    if (const int* i = std::get_if<int>(&value)) {
      EXPECT_EQ(image.spec().get_int_attribute(key, -12345), *i) << key;
    } else {
      EXPECT_EQ(image.spec().get_string_attribute(key, "<none>"), std::get<std::string>(value)) << key;
    }
  }
  fs::remove(out);
}

// The SIMD kernels for any x86-64 CPU (DIRECTLIGHT_KERNELS=sse, lib/src/cpu_kernels.h) render
// the AVX2 kernels' images to the bit, through every path that uses them: the light tree's
// 4- and 8-wide levels (manylights, sunroom's interior), the sun's stratified sets (sunroom),
// the jitter and per-light's paired points (cornell2 at 32 spp). On a CPU without AVX2 both
// renders take the same kernels and the test shows only that the switch changes nothing.
TEST(Defaults, SseKernelsRenderTheAvxKernelsImages) {
  for (const char* name : {"manylights.json", "sunroom.json", "cornell2.json"}) {
    const fs::path scene = fs::path(DL_SOURCE_DIR) / "scenes" / name;
    std::vector<std::vector<float>> pixels;
    for (const char* kernels : {"", "DIRECTLIGHT_KERNELS=sse "}) {
      const fs::path out = fs::temp_directory_path() / ("dl_kernels_" + std::to_string(::getpid()) + ".exr");
      const std::string command = std::string(kernels) + DLRENDER + " '" + scene.string() +
                                  "' -q --spp 32 --resolution 32x24 -o '" + out.string() + "'";
      ASSERT_EQ(std::system(command.c_str()), 0) << command;
      OIIO::ImageBuf image(out.string());
      ASSERT_TRUE(image.read(0, 0, true, OIIO::TypeDesc::FLOAT)) << image.geterror();
      std::vector<float>& p = pixels.emplace_back(std::size_t(32) * 24 * 3);
      ASSERT_TRUE(image.get_pixels(OIIO::ROI(0, 32, 0, 24, 0, 1, 0, 3), OIIO::TypeDesc::FLOAT, p.data()));
      fs::remove(out);
    }
    EXPECT_EQ(std::memcmp(pixels[0].data(), pixels[1].data(), pixels[0].size() * sizeof(float)), 0) << name;
    double sum = 0;
    for (const float v : pixels[0]) sum += double(v);
    EXPECT_GT(sum, 0.0) << name << ": a black image would compare equal for nothing";
  }
}

}  // namespace
