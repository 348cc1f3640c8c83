#include <directlight/error.h>
#include <directlight/image_io.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imageio.h>

#include "temporary_file.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <system_error>

namespace dl {
namespace {

namespace fs = std::filesystem;
using namespace OIIO;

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

bool is_complete_image(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return false;
  auto in = ImageInput::open(file.string());
  if (!in) {
    (void)OIIO::geterror();  // clear the message OpenImageIO keeps for this thread
    return false;
  }
  const ImageSpec& spec = in->spec();
  std::vector<float> pixels(std::size_t(spec.width) * spec.height * spec.nchannels);
  const bool ok = spec.width > 0 && spec.height > 0 &&
                  in->read_image(0, 0, 0, spec.nchannels, TypeDesc::FLOAT, pixels.data());
  if (!ok) (void)in->geterror();
  return ok;
}

void write_image(const fs::path& file, const Film& film, const ImageMetadata& metadata,
                 const ImageOptions& options) {
  const std::string ext = lower_extension(file);
  if (!is_supported_image(file))
    throw Error(file.string() + ": unknown image extension '" + ext +
                "' (expected .exr, .png, .jpg or .tif)");
  const fs::path folder = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  if (!fs::is_directory(folder))
    throw Error(file.string() + ": output folder '" + folder.string() + "' does not exist");

  std::vector<float> rgb(film.mean.size() * 3);
  for (std::size_t i = 0; i < film.mean.size(); ++i)
    for (int c = 0; c < 3; ++c) rgb[3 * i + c] = film.mean[i][c];
  TypeDesc file_type = options.half ? TypeDesc::HALF : TypeDesc::FLOAT;
  std::string colorspace = "scene-linear Rec.709";
  if (is_display_image(file)) {
    // Display-referred: exposure, then the OCIO display/view transform, quantized on write.
    const float gain = std::exp2(options.exposure);
    if (gain != 1.0f)
      for (float& v : rgb) v *= gain;
    std::optional<DisplayTransform> fallback;
    if (!options.display) fallback.emplace();  // $OCIO or the built-in config
    const DisplayTransform& display = options.display ? *options.display : *fallback;
    display.apply(rgb.data(), film.width, film.height);
    colorspace = display.display() + " / " + display.view();
    file_type = ext == ".tif" || ext == ".tiff" ? TypeDesc::UINT16 : TypeDesc::UINT8;
  }
  ImageSpec spec(film.width, film.height, 3, TypeDesc::FLOAT);
  if (ext == ".exr") spec.attribute("compression", "zip");
  // OIIO 2.4 does not keep oiio:ColorSpace in EXR files, hence a key of our own.
  spec.attribute("dl:colorspace", colorspace);
  for (const auto& [k, v] : metadata.strings) spec.attribute(k, v);
  // EXR keeps typed attributes; the other formats' text chunks keep strings only.
  const bool typed = ext == ".exr";
  for (const auto& [k, v] : metadata.ints)
    typed ? spec.attribute(k, v) : spec.attribute(k, std::to_string(v));
  for (const auto& [k, v] : metadata.floats)
    typed ? spec.attribute(k, v) : spec.attribute(k, Strutil::fmt::format("{}", v));
  // TIFF and JPEG writers drop attributes they do not know: keep the metadata in the one
  // free-text field they all have.
  if (ext != ".exr" && ext != ".png") {
    std::string text = "dl:colorspace=" + colorspace;
    for (const auto& [k, v] : metadata.strings) text += "\n" + k + "=" + v;
    for (const auto& [k, v] : metadata.ints) text += "\n" + k + "=" + std::to_string(v);
    for (const auto& [k, v] : metadata.floats) text += "\n" + k + "=" + Strutil::fmt::format("{}", v);
    spec.attribute("ImageDescription", text);
  }
  ImageBuf out(spec);
  out.set_pixels(ROI(0, film.width, 0, film.height, 0, 1, 0, 3), TypeDesc::FLOAT, rgb.data());

  const fs::path tmp = detail::temporary_name(file);
  if (!out.write(tmp.string(), file_type)) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error(file.string() + ": cannot write image: " + out.geterror());
  }
  detail::move_into_place(tmp, file);
}

}  // namespace dl
