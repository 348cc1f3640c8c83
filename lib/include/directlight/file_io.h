#pragma once
// Whole files, read and written safely: what every reader and writer of libdirectlight and its
// tools goes through.
//   read_file:  only a regular file is opened (a FIFO would block, /dev/zero never ends), and no
//               more is read than its size.
//   write_file: the bytes go to a temporary file beside the target, every write and the close
//               are checked (a full disk shows at either), and only a complete file is renamed
//               into place; on any failure the temporary file is removed.

#include <directlight/export.h>

#include <filesystem>
#include <string>
#include <string_view>

namespace dl {

// The bytes of `file`. Throws dl::Error "FILE: WHY" if it is not a regular file (a folder, a
// FIFO, a device, a dangling or looping link) or cannot be read whole.
DL_API std::string read_file(const std::filesystem::path& file);

// Writes `bytes` to `file`, whole or not at all. Throws dl::Error "FILE: WHY" with the system's
// reason (e.g. "No space left on device").
DL_API void write_file(const std::filesystem::path& file, std::string_view bytes);

}  // namespace dl
