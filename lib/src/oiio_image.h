#pragma once
// Display-referred images (.png, .jpg, .tif) through OpenImageIO (internal). OpenImageIO and its
// plugins' libraries take 0.4 s to load, so a shared libdirectlight keeps them in a module of
// their own (libdirectlight_oiio.so, in the folder `directlight` beside the library) that it
// loads on the first display image; a static one links them in.

#include <directlight/image_io.h>

#include <string>

namespace dl::detail {

struct DisplayImage {
  const char* file = nullptr;  // the file it is for: its extension names the format
  int width = 0, height = 0;
  const float* rgb = nullptr;  // interleaved, display-referred, in [0, 1] where it will be kept
  bool sixteen_bit = false;    // else 8-bit
  const ImageMetadata* metadata = nullptr;
  const char* colorspace = nullptr;
};

// The module's entry points, loaded on first use. Throws dl::Error if the module cannot be
// loaded (naming the file looked for).
struct OiioModule {
  // The bytes of the image file, encoded in memory (dl::write_file then checks every write of
  // them); false with `error` set.
  bool (*encode)(const DisplayImage& image, std::string& bytes, std::string& error);
  bool (*is_complete)(const char* file);
};
const OiioModule& oiio_module();

}  // namespace dl::detail

// The module's exported functions, reached by name.
extern "C" bool dl_oiio_encode(const dl::detail::DisplayImage& image, std::string& bytes,
                               std::string& error);
extern "C" bool dl_oiio_is_complete(const char* file);
