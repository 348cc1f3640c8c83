#pragma once
// OpenEXR files through OpenEXR itself (internal): the format every render writes, without
// loading OpenImageIO and the 260 libraries its plugins bring (0.4 s before main).

#include <directlight/image_io.h>

#include <filesystem>
#include <string>

namespace dl::detail {

// Writes interleaved RGB as R, G, B channels (half or float), zip compression, with `metadata`
// as typed attributes and `colorspace` as dl:colorspace. Throws dl::Error with OpenEXR's message.
void write_exr(const std::filesystem::path& file, int width, int height, const float* rgb, bool half,
               const ImageMetadata& metadata, const std::string& colorspace);

// Whether `file` is an EXR that reads back whole (every scanline of its data window).
bool is_complete_exr(const std::filesystem::path& file);

}  // namespace dl::detail
