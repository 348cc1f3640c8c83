#include <directlight/error.h>
#include <directlight/file_io.h>
#include <directlight/image_io.h>

#include "exr_image.h"
#include "oiio_image.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <system_error>

namespace dl {
namespace {

namespace fs = std::filesystem;

std::string lower_extension(const fs::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace

bool is_display_image(const fs::path& file) {
  const std::string ext = lower_extension(file);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff";
}

bool is_supported_image(const fs::path& file) {
  return lower_extension(file) == ".exr" || is_display_image(file);
}

void load_image_writer(const fs::path& file) {
  if (is_display_image(file)) (void)detail::oiio_module();
}

bool is_complete_image(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return false;
  if (lower_extension(file) == ".exr") return detail::is_complete_exr(file);
  return detail::oiio_module().is_complete(file.c_str());
}

void write_image(const fs::path& file, const Film& film, const ImageMetadata& metadata,
                 const ImageOptions& options) {
  const std::string ext = lower_extension(file);
  if (!is_supported_image(file))
    throw Error(file.string() + ": unknown image extension '" + ext +
                "' (expected .exr, .png, .jpg or .tif)");
  const fs::path folder = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw Error(file.string() + ": output folder '" + folder.string() + "' does not exist");

  std::vector<float> rgb(film.mean.size() * 3);
  for (std::size_t i = 0; i < film.mean.size(); ++i)
    for (int c = 0; c < 3; ++c) rgb[3 * i + c] = film.mean[i][c];
  // Encoded in memory, then written whole or not at all (file_io.h).
  std::string bytes;
  if (ext == ".exr") {
    try {
      bytes = detail::encode_exr(film.width, film.height, rgb.data(), options.half, metadata,
                                 "scene-linear Rec.709");
    } catch (const Error& e) {
      throw Error(file.string() + ": cannot write image: " + e.what());
    }
  } else {
    // Display-referred: exposure, then the OCIO display/view transform, quantized on write.
    const detail::OiioModule& oiio = detail::oiio_module();  // before any work: it may be missing
    const float gain = std::exp2(options.exposure);
    if (gain != 1.0f)
      for (float& v : rgb) v *= gain;
    std::optional<DisplayTransform> fallback;
    if (!options.display) fallback.emplace();  // $OCIO or the built-in config
    const DisplayTransform& display = options.display ? *options.display : *fallback;
    display.apply(rgb.data(), film.width, film.height);
    const std::string colorspace = display.display() + " / " + display.view();
    detail::DisplayImage image;
    const std::string name = file.string();
    image.file = name.c_str();
    image.width = film.width;
    image.height = film.height;
    image.rgb = rgb.data();
    image.sixteen_bit = ext == ".tif" || ext == ".tiff";
    image.metadata = &metadata;
    image.colorspace = colorspace.c_str();
    std::string error;
    if (!oiio.encode(image, bytes, error)) throw Error(file.string() + ": cannot write image: " + error);
  }
  write_file(file, bytes);
}

}  // namespace dl
