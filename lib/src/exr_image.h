#pragma once
// OpenEXR files through OpenEXR itself (internal): the format every render writes, without
// loading OpenImageIO and the 260 libraries its plugins bring (0.4 s before main).

#include <directlight/image_io.h>

#include <filesystem>
#include <string>

namespace dl::detail {

// The bytes of an EXR file of interleaved RGB as R, G, B channels (half or float), zip
// compression, with `metadata` as typed attributes and `colorspace` as dl:colorspace. Encoded in
// memory, so that dl::write_file checks every write of it (OpenEXR's own file stream drops the
// error of its last flush). Throws dl::Error with OpenEXR's message.
std::string encode_exr(int width, int height, const float* rgb, bool half, const ImageMetadata& metadata,
                       const std::string& colorspace);

// Whether `file` is an EXR that reads back whole (every scanline of its data window).
bool is_complete_exr(const std::filesystem::path& file);

}  // namespace dl::detail
