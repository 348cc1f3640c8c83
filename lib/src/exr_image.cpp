#include "exr_image.h"

#include <directlight/error.h>

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/IlmThreadPool.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace dl::detail {

namespace {

// Zip compresses blocks of 16 scanlines independently: threads pay on large frames (a 2048^2
// float frame takes 1.2 s on one thread). OpenEXR's tasks run on its global pool, which has no
// threads until someone gives it some: give it some once, unless the application already has
// (OpenImageIO, which wrote these files before, does the same).
int compression_threads() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (IlmThread::ThreadPool::globalThreadPool().numThreads() == 0)
      Imf::setGlobalThreadCount(static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u)));
  });
  return Imf::globalThreadCount();
}

// An OpenEXR output stream into memory; OpenEXR seeks back to write the offset table.
class MemoryStream : public Imf::OStream {
 public:
  MemoryStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    const std::size_t end = pos_ + static_cast<std::size_t>(n);
    if (end > bytes_.size()) bytes_.resize(end);
    std::memcpy(bytes_.data() + pos_, c, static_cast<std::size_t>(n));
    pos_ = end;
  }
  std::uint64_t tellp() override { return pos_; }
  void seekp(std::uint64_t pos) override { pos_ = static_cast<std::size_t>(pos); }
  std::string take() { return std::move(bytes_); }

 private:
  std::string bytes_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string encode_exr(int width, int height, const float* rgb, bool half, const ImageMetadata& metadata,
                       const std::string& colorspace) {
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const Imf::PixelType type = half ? Imf::HALF : Imf::FLOAT;
    const char* names[3] = {"R", "G", "B"};
    for (const char* n : names) header.channels().insert(n, Imf::Channel(type));
    header.insert("dl:colorspace", Imf::StringAttribute(colorspace));
    for (const auto& [k, v] : metadata.strings) header.insert(k, Imf::StringAttribute(v));
    for (const auto& [k, v] : metadata.ints) header.insert(k, Imf::IntAttribute(v));
    for (const auto& [k, v] : metadata.floats) header.insert(k, Imf::FloatAttribute(v));

    const std::size_t n = std::size_t(width) * height * 3;
    std::vector<Imath::half> halves;
    const char* base = reinterpret_cast<const char*>(rgb);
    std::size_t size = sizeof(float);
    if (half) {
      halves.assign(rgb, rgb + n);
      base = reinterpret_cast<const char*>(halves.data());
      size = sizeof(Imath::half);
    }
    Imf::FrameBuffer frame;
    for (int c = 0; c < 3; ++c)
      frame.insert(names[c], Imf::Slice(type, const_cast<char*>(base + c * size), 3 * size,
                                        3 * size * std::size_t(width)));
    MemoryStream stream;
    {
      // The offset table is written when `out` is destroyed: the bytes are whole after it.
      Imf::OutputFile out(stream, header, compression_threads());
      out.setFrameBuffer(frame);
      out.writePixels(height);
    }
    return stream.take();
  } catch (const std::exception& e) {
    throw Error(e.what());
  }
}

bool is_complete_exr(const std::filesystem::path& file) {
  try {
    Imf::InputFile in(file.c_str());
    if (!in.isComplete()) return false;
    const Imath::Box2i window = in.header().dataWindow();
    if (in.header().channels().begin() == in.header().channels().end()) return false;
    // One channel, every scanline into one row (y stride 0): each block is read and
    // decompressed, and the memory is one row's whatever the header claims.
    const char* channel = in.header().channels().begin().name();
    std::vector<float> row(std::size_t(window.max.x - window.min.x) + 1);
    Imf::FrameBuffer frame;
    char* origin = reinterpret_cast<char*>(row.data()) - std::ptrdiff_t(window.min.x) * sizeof(float);
    frame.insert(channel, Imf::Slice(Imf::FLOAT, origin, sizeof(float), 0));
    in.setFrameBuffer(frame);
    in.readPixels(window.min.y, window.max.y);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace dl::detail
