#pragma once
// What dlrender and dlfit share on the command line: one-line errors "PROGRAM: error: ..." with
// exit status 2 for a bad command line and 1 for anything else, number flags in plain decimal,
// and output folders checked before any work.

#include <CLI/CLI.hpp>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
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

// The folder a file will be written to must exist and be writable before any work is done.
inline void check_output_folder(const char* flag, const std::filesystem::path& file) {
  namespace fs = std::filesystem;
  const fs::path folder = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    fail(std::string(flag) + ": " + file.string() + ": output folder '" + folder.string() +
         "' does not exist", 2);
  if (::access(folder.c_str(), W_OK) != 0)
    fail(std::string(flag) + ": " + file.string() + ": output folder '" + folder.string() +
         "' is not writable", 2);
}

}  // namespace dltools
