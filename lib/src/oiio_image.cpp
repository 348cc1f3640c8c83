// The OpenImageIO module: display-referred images, with the metadata as text.

#include "oiio_image.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <vector>

using namespace OIIO;

namespace {

std::string lower_extension(const char* file) {
  std::string ext = std::filesystem::path(file).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) bool dl_oiio_write(
    const dl::detail::DisplayImage& image, std::string& error) {
  const dl::ImageMetadata& metadata = *image.metadata;
  ImageSpec spec(image.width, image.height, 3, TypeDesc::FLOAT);
  // OIIO 2.4 does not keep oiio:ColorSpace in its files, hence a key of our own.
  spec.attribute("dl:colorspace", image.colorspace);
  // Text chunks and descriptions keep strings only.
  for (const auto& [k, v] : metadata.strings) spec.attribute(k, v);
  for (const auto& [k, v] : metadata.ints) spec.attribute(k, std::to_string(v));
  for (const auto& [k, v] : metadata.floats) spec.attribute(k, Strutil::fmt::format("{}", v));
  // TIFF and JPEG writers drop attributes they do not know: keep the metadata in the one
  // free-text field they all have.
  if (lower_extension(image.file) != ".png") {
    std::string text = std::string("dl:colorspace=") + image.colorspace;
    for (const auto& [k, v] : metadata.strings) text += "\n" + k + "=" + v;
    for (const auto& [k, v] : metadata.ints) text += "\n" + k + "=" + std::to_string(v);
    for (const auto& [k, v] : metadata.floats) text += "\n" + k + "=" + Strutil::fmt::format("{}", v);
    spec.attribute("ImageDescription", text);
  }
  ImageBuf out(spec);
  out.set_pixels(ROI(0, image.width, 0, image.height, 0, 1, 0, 3), TypeDesc::FLOAT, image.rgb);
  if (out.write(image.file, image.sixteen_bit ? TypeDesc::UINT16 : TypeDesc::UINT8)) return true;
  error = out.geterror();
  return false;
}

extern "C" __attribute__((visibility("default"))) bool dl_oiio_is_complete(const char* file) {
  auto in = ImageInput::open(file);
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
