#pragma once
// Writing films. The format follows the extension:
//   .exr              scene-linear Rec.709 RGB, float (or half), zip compression (OpenEXR);
//   .png .jpg .tif    display-referred through an OpenColorIO display/view transform, 8-bit
//                     (.tif: 16-bit) (OpenImageIO, loaded on the first such image).
// A file is encoded in memory and written by dl::write_file (file_io.h): to a temporary name in
// its destination folder, every write and the close checked, then renamed into place, so a
// failed write (a full disk) leaves no partial file and a reader never sees half an image.

#include <directlight/export.h>
#include <directlight/film.h>

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace dl {

// Extra typed metadata for the file's header: typed EXR attributes, PNG text chunks, and for TIFF
// and JPEG one "key=value" line each in ImageDescription.
struct DL_API ImageMetadata {
  std::vector<std::pair<std::string, std::string>> strings;
  std::vector<std::pair<std::string, int>> ints;
  std::vector<std::pair<std::string, float>> floats;
};

// An OpenColorIO display/view transform from scene-linear, validated once and reused per frame.
class DL_API DisplayTransform {
 public:
  // `config`: an OCIO config file; empty: $OCIO if set, else libdirectlight's built-in config
  // (scene-linear Rec.709 to an sRGB display). `display`, `view`: empty for the config's
  // defaults. Throws dl::Error for an invalid config or a display or view it lacks.
  DisplayTransform(const std::string& config = "", const std::string& display = "",
                   const std::string& view = "");
  ~DisplayTransform();
  DisplayTransform(DisplayTransform&&) noexcept;
  DisplayTransform& operator=(DisplayTransform&&) noexcept;

  bool is_builtin() const;                 // no $OCIO, no config given
  const std::string& config_name() const;  // the file, or "built-in"
  const std::string& display() const;
  const std::string& view() const;

  // Transforms interleaved RGB pixels in place.
  void apply(float* rgb, int width, int height) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct DL_API ImageOptions {
  bool half = false;                         // EXR: half floats instead of float
  float exposure = 0.0f;                     // stops, applied before a display transform
  const DisplayTransform* display = nullptr; // for display-referred files; null: the built-in
};

// Throws dl::Error naming the file if the extension is unknown or the write fails.
DL_API void write_image(const std::filesystem::path& file, const Film& film,
                 const ImageMetadata& metadata = {}, const ImageOptions& options = {});

// Whether `file` names a format write_image knows.
DL_API bool is_supported_image(const std::filesystem::path& file);
// Whether `file` names a display-referred format (.png, .jpg, .jpeg, .tif, .tiff).
DL_API bool is_display_image(const std::filesystem::path& file);
// Loads what writing `file`'s format needs (OpenImageIO's module, for display images), so that
// a broken installation shows before any rendering; throws dl::Error if it cannot.
DL_API void load_image_writer(const std::filesystem::path& file);

// Whether `file` exists and reads back as a complete image (every pixel), e.g. to skip frames
// already rendered; a truncated file is not complete.
DL_API bool is_complete_image(const std::filesystem::path& file);

}  // namespace dl
