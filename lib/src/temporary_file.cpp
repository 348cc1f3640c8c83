#include "temporary_file.h"

#include <directlight/error.h>

#include <atomic>
#include <string>
#include <system_error>
#include <unistd.h>

namespace dl::detail {

namespace fs = std::filesystem;

fs::path temporary_name(const fs::path& file) {
  static std::atomic<unsigned> counter{0};
  return file.parent_path() / ("." + file.stem().string() + ".tmp-" + std::to_string(::getpid()) +
                               "-" + std::to_string(counter++) + file.extension().string());
}

void move_into_place(const fs::path& tmp, const fs::path& file) {
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    throw Error(file.string() + ": cannot move the finished file into place: " + why);
  }
}

}  // namespace dl::detail
