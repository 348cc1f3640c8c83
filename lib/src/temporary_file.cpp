// Whole files (directlight/file_io.h), through POSIX calls: each one's error is checked, which
// buffered streams would hide until a destructor drops it.

#include "temporary_file.h"

#include <directlight/error.h>
#include <directlight/file_io.h>

#include <atomic>
#include <cerrno>
#include <cstring>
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

const char* file_type(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

Error system_error(const fs::path& file, const std::string& what, int err) {
  return Error(file.string() + ": " + what + ": " + std::strerror(err));
}

}  // namespace

std::string read_file(const fs::path& file) {
  // stat before open: opening a FIFO for reading blocks until a writer comes.
  struct stat before{};
  if (::stat(file.c_str(), &before) != 0) throw system_error(file, "cannot open", errno);
  if (!S_ISREG(before.st_mode))
    throw Error(file.string() + ": is " + file_type(before.st_mode) + ", not a regular file");
  // O_NONBLOCK: should the name have been replaced by a FIFO since, open still returns, and
  // fstat tells.
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw system_error(file, "cannot open", errno);
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error(file.string() + ": is not a regular file");
  }
  // Bounded by the size: a file that grows while it is read is read as it was.
  std::string bytes(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : 0;
      ::close(fd);
      if (err) throw system_error(file, "cannot read", err);
      throw Error(file.string() + ": cannot read: it shrank while it was read");
    }
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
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
