// The OpenImageIO module: display-referred images, with the metadata as text.

#include "oiio_image.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <memory>
#include <utility>
#include <vector>

using namespace OIIO;

namespace {

std::string lower_extension(const char* file) {
  std::string ext = std::filesystem::path(file).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// A file in memory that can be read back as it is written: libtiff reads its directories again
// to link the next one (OpenImageIO's IOVecOutput cannot be read, and its Exif directory fails).
class MemoryFile final : public Filesystem::IOProxy {
 public:
  MemoryFile() : IOProxy("", Write) {}
  const char* proxytype() const override { return "dl-memory"; }
  size_t read(void* buf, size_t n) override { return advance(pread(buf, n, m_pos)); }
  size_t write(const void* buf, size_t n) override { return advance(pwrite(buf, n, m_pos)); }
  size_t pread(void* buf, size_t n, int64_t offset) override {
    if (offset < 0 || static_cast<std::size_t>(offset) >= bytes.size()) return 0;
    n = std::min(n, bytes.size() - static_cast<std::size_t>(offset));
    std::memcpy(buf, bytes.data() + offset, n);
    return n;
  }
  size_t pwrite(const void* buf, size_t n, int64_t offset) override {
    if (offset < 0) return 0;
    const std::size_t end = static_cast<std::size_t>(offset) + n;
    if (end > bytes.size()) bytes.resize(end);
    std::memcpy(bytes.data() + offset, buf, n);
    return n;
  }
  size_t size() const override { return bytes.size(); }

  std::string bytes;

 private:
  size_t advance(size_t n) {
    m_pos += static_cast<int64_t>(n);
    return n;
  }
};

// Whether the image `in` opened reads back whole (width x height, if given): every pixel decoded.
// Sizes past any dlrender writes (16384^2) are refused before anything is allocated for them.
bool reads_whole(std::unique_ptr<ImageInput> in, int width, int height) {
  if (!in) {
    (void)OIIO::geterror();  // clear the message OpenImageIO keeps for this thread
    return false;
  }
  const ImageSpec& spec = in->spec();
  constexpr int kMaxSide = 16384, kMaxChannels = 4;
  bool ok = spec.width > 0 && spec.height > 0 && spec.width <= kMaxSide && spec.height <= kMaxSide &&
            spec.nchannels > 0 && spec.nchannels <= kMaxChannels &&
            (width == 0 || (spec.width == width && spec.height == height));
  if (ok) {
    std::vector<float> pixels(std::size_t(spec.width) * spec.height * spec.nchannels);
    ok = in->read_image(0, 0, 0, spec.nchannels, TypeDesc::FLOAT, pixels.data());
  }
  (void)in->geterror();
  return ok;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) bool dl_oiio_encode(
    const dl::detail::DisplayImage& image, std::string& bytes, std::string& error) {
  const dl::ImageMetadata& metadata = *image.metadata;
  ImageSpec spec(image.width, image.height, 3, image.sixteen_bit ? TypeDesc::UINT16 : TypeDesc::UINT8);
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
  // Into memory (PNG, JPEG and TIFF writers all take an IOProxy): the codecs never see a full
  // disk, so none of them prints its own message or leaves a file behind; dl::write_file writes
  // the bytes.
  MemoryFile proxy;
  auto out = ImageOutput::create(image.file);
  bool ok = out && out->set_ioproxy(&proxy) && out->open(image.file, spec) &&
            out->write_image(TypeDesc::FLOAT, image.rgb);
  // close() finishes the file (libpng's last chunks, libjpeg's trailer): checked too.
  if (out) ok = out->close() && ok;
  // has_error() cannot decide: OIIO 2.4's TIFF writer leaves "failed TIFFWriteCustomDirectory()
  // of the Exif data" on every good file. The bytes decoding whole can.
  if (ok) {
    Filesystem::IOMemReader reader(proxy.bytes.data(), proxy.bytes.size());
    ok = reads_whole(ImageInput::open(image.file, nullptr, &reader), image.width, image.height);
    if (!ok) error = "the encoded image does not read back whole";
  } else {
    error = out ? out->geterror() : OIIO::geterror();
    if (error.empty()) error = "OpenImageIO reported a failure without a message";
  }
  if (out) (void)out->geterror();  // clear what is left, for the next image
  if (!ok) return false;
  bytes = std::move(proxy.bytes);
  return true;
}

extern "C" __attribute__((visibility("default"))) bool dl_oiio_is_complete(const char* file) {
  return reads_whole(ImageInput::open(file), 0, 0);
}
