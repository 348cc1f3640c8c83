#pragma once
// Writing a file so that it appears whole or not at all (internal): write to temporary_name(file),
// then move_into_place. A crash or a failed write leaves no partial file under the final name.

#include <filesystem>

namespace dl::detail {

// A name beside `file`, unique to this process and call, with the same extension (OpenImageIO
// picks the format by it).
std::filesystem::path temporary_name(const std::filesystem::path& file);

// Renames tmp to file; on failure removes tmp and throws dl::Error naming `file`.
void move_into_place(const std::filesystem::path& tmp, const std::filesystem::path& file);

}  // namespace dl::detail
