// Whole files (directlight/file_io.h), through POSIX calls: each one's error is checked, which
// buffered streams would hide until a destructor drops it.

#include "temporary_file.h"

#include "input_checks.h"

#include <directlight/error.h>
#include <directlight/file_io.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <limits>
#include <fcntl.h>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace dl {

namespace fs = std::filesystem;

namespace detail {

fs::path temporary_name(const fs::path& file) {
  static std::atomic<unsigned> counter{0};
  return file.parent_path() / ("." + file.stem().string() + ".tmp-" + std::to_string(::getpid()) +
                               "-" + std::to_string(counter++) + file.extension().string());
}

}  // namespace detail

namespace {

Error system_error(const fs::path& file, const std::string& what, int err) {
  return Error(file.string() + ": " + what + ": " + std::strerror(err));
}

}  // namespace

std::string read_file(const fs::path& file) {
  // The scene readers' reader: stat before open (opening a FIFO blocks until a writer comes), an
  // O_NONBLOCK open checked again with fstat, and no more read than the size.
  std::string bytes, problem;
  if (!detail::read_regular_file(file, std::numeric_limits<std::uintmax_t>::max(), &bytes, &problem))
    throw Error(file.string() + ": " + problem);
  return bytes;
}

void write_file(const fs::path& file, std::string_view bytes) {
  const fs::path tmp = detail::temporary_name(file);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) throw system_error(file, "cannot create a temporary file beside it", errno);
  auto fail = [&](const char* what, int err) {
    ::unlink(tmp.c_str());
    throw system_error(file, what, err);
  };
  for (std::size_t done = 0; done < bytes.size();) {
    // A signal's handler returns (SA_RESTART, or EINTR here): the write goes on.
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      fail("cannot write", err);
    }
    done += static_cast<std::size_t>(n);
  }
  // Network file systems and quotas may report a full disk only here.
  if (::close(fd) != 0) fail("cannot write (on close)", errno);
  if (::rename(tmp.c_str(), file.c_str()) != 0) fail("cannot move the finished file into place", errno);
}

}  // namespace dl
