#pragma once
// The names of temporary files (internal): dl::write_file (directlight/file_io.h) writes to one
// beside its target and renames it into place.

#include <filesystem>

namespace dl::detail {

// A hidden name beside `file`, unique to this process and call, with the same extension:
// ".NAME.tmp-PID-N.EXT". Tests look for this shape to prove nothing was left behind.
std::filesystem::path temporary_name(const std::filesystem::path& file);

}  // namespace dl::detail
