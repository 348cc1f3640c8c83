#include "exr_image.h"

#include <directlight/error.h>

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/IlmThreadPool.h>

#include <algorithm>
#include <exception>
#include <mutex>
#include <thread>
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

}  // namespace

void write_exr(const std::filesystem::path& file, int width, int height, const float* rgb, bool half,
               const ImageMetadata& metadata, const std::string& colorspace) {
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
    Imf::OutputFile out(file.c_str(), header, compression_threads());
    out.setFrameBuffer(frame);
    out.writePixels(height);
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
