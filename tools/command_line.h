#pragma once
// What dlrender and dlfit share on the command line: one-line errors "PROGRAM: error: ..." with
// exit status 2 for a bad command line and 1 for anything else (whatever exception reaches main),
// number flags in plain decimal, output files and folders checked before any work, and
// SIGINT/SIGTERM turned into a clean stop with exit status 130/143.

#include <CLI/CLI.hpp>

#include <cerrno>
#include <charconv>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fcntl.h>
#include <filesystem>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <type_traits>
#include <unistd.h>

namespace dltools {

// The name errors start with; main sets it first.
inline const char* program = "dl";

[[noreturn]] inline void fail(const std::string& message, int status = 1) {
  std::fprintf(stderr, "%s: error: %s\n", program, message.c_str());
  std::exit(status);
}

// Parses argv; an exit status when main should return at once: 0 after --help or --version,
// 2 after one error line for a command line CLI11 cannot parse.
inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: error: %s (see %s --help)\n", program, e.what(), program);
    return 2;
  }
  return std::nullopt;
}

// A number flag in plain decimal (CLI11 would also take hex, octal and wrapped negatives).
template <typename T>
T parse_number(const std::string& flag, const std::string& text, T lo, T hi) {
  T value{};
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec == std::errc::result_out_of_range) fail(flag + ": '" + text + "' is out of range", 2);
  if (ec != std::errc() || ptr != end || text.empty())
    fail(flag + ": '" + text + "' is not a decimal number", 2);
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(value)) fail(flag + ": '" + text + "' is not a finite number", 2);
  if (value < lo || value > hi)
    fail(flag + ": " + text + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", 2);
  return value;
}

// A file to be written. Its folder may be missing: the tools make it when they write, as
// Blender, Houdini's output drivers and dlbatch do, so a farm path needs no mkdir first. What is
// checked before any work, with exit status 2: the nearest folder that exists takes a new entry
// (tried with a probe file, which also catches a read-only file system, /proc, and root's writes
// where access() would say yes), nothing on the way is a file or a name too long, and the file
// itself is not something other than a regular file (a folder, /dev/stdout). Nothing is
// made yet, so a refused run leaves nothing behind, not even a folder. For a frame pattern,
// `file` is one frame's name and only its folder is checked (each frame's file fails that frame
// alone).
inline void check_output_file(const char* flag, const std::filesystem::path& file, bool pattern = false) {
  namespace fs = std::filesystem;
  const fs::path folder = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  const std::string what = std::string(flag) + ": " + file.string() + ": ";
  std::error_code ec;
  // Up from the folder to the first name that exists (a dangling symlink counts: it is refused
  // below, rather than made into a folder somewhere else).
  fs::path existing = folder;
  for (;;) {
    if (fs::exists(fs::symlink_status(existing, ec))) break;
    // Only "not there" leads up; anything else (a name too long, no permission) is the answer.
    if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory)
      fail(what + "output folder '" + existing.string() + "': " + ec.message(), 2);
    existing = existing.parent_path();
    if (existing.empty()) {
      existing = ".";
      break;
    }
  }
  if (!fs::is_directory(existing, ec))
    fail(what + "'" + existing.string() + "' is not a folder", 2);
  const fs::file_status status = fs::symlink_status(file, ec);
  if (!pattern && fs::exists(status) && !fs::is_regular_file(status))
    fail(what + "exists and is not a regular file; it would be replaced", 2);
  const fs::path probe = existing / (".dl-probe-" + std::to_string(::getpid()));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0)
    fail(what + "output folder '" + existing.string() + "' is not writable: " + std::strerror(errno), 2);
  ::close(fd);
  ::unlink(probe.c_str());
}

// Makes the folder a checked output goes to (and its parents), just before the file is written:
// a failure here (the disk, a folder removed meanwhile) is the write's failure, one line.
inline void make_output_folder(const std::filesystem::path& file) {
  namespace fs = std::filesystem;
  const fs::path folder = file.parent_path();
  if (folder.empty()) return;
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) throw std::runtime_error(file.string() + ": cannot create its folder '" + folder.string() +
                                   "': " + ec.message());
}

// --- SIGINT and SIGTERM: the handler only records the signal (async-signal-safe); the tools look
// at it between frames and in the renderer's progress callback, finish or abandon the current
// step (a file is written whole or not at all, dl::write_file), and exit 128 + the signal. ---
inline volatile std::sig_atomic_t interrupted = 0;

extern "C" inline void record_signal(int signal) { interrupted = signal; }

inline void catch_interrupts() {
  struct sigaction action {};
  action.sa_handler = record_signal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;  // a write in progress goes on
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  // A closed stdout is a write error to report in one line, not a death by SIGPIPE.
  std::signal(SIGPIPE, SIG_IGN);
}

// Thrown from a progress callback to abandon a render: it unwinds through the library's threads.
struct Interrupted : std::exception {
  const char* what() const noexcept override { return "interrupted"; }
};

inline void throw_if_interrupted() {
  if (interrupted) throw Interrupted();
}

// After a signal: one line, exit 130 (SIGINT) or 143 (SIGTERM).
[[noreturn]] inline void exit_interrupted(const std::string& where) {
  const int signal = interrupted ? static_cast<int>(interrupted) : SIGINT;
  std::fprintf(stderr, "%s: error: interrupted by %s%s%s; no partial file left\n", program,
               signal == SIGTERM ? "SIGTERM" : "SIGINT", where.empty() ? "" : " ", where.c_str());
  std::exit(128 + signal);
}

inline void exit_if_interrupted(const std::string& where = "") {
  if (interrupted) exit_interrupted(where);
}

// One line for an exception: std::bad_alloc's what() says nothing to a user.
inline std::string describe(const std::exception& e) {
  if (dynamic_cast<const std::bad_alloc*>(&e)) return "out of memory";
  return e.what();
}

// main's body, with every exception that reaches it made one error line and exit status 1 (never
// an abort), and the same for one that reaches std::terminate on another thread.
template <typename Body>
int run_main(Body body) {
  std::set_terminate([] {
    std::string why = "internal error";
    if (const std::exception_ptr e = std::current_exception()) {
      try {
        std::rethrow_exception(e);
      } catch (const std::exception& x) {
        why = describe(x);
      } catch (...) {
      }
    }
    std::fprintf(stderr, "%s: error: %s\n", program, why.c_str());
    std::_Exit(1);
  });
  try {
    return body();
  } catch (const Interrupted&) {
    exit_interrupted("");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program, describe(e).c_str());
  } catch (...) {
    std::fprintf(stderr, "%s: error: unknown exception\n", program);
  }
  return 1;
}

}  // namespace dltools
