#include "frame_range.h"

#include <directlight/error.h>

#include <algorithm>
#include <charconv>
#include <cctype>
#include <set>
#include <stdexcept>

namespace dlrender {
namespace {

// Reads a (possibly negative) decimal integer at text[pos], advancing pos; false if there is none.
bool read_int(const std::string& text, std::size_t& pos, int& value) {
  const char* begin = text.data() + pos;
  const auto [p, ec] = std::from_chars(begin, text.data() + text.size(), value);
  if (ec != std::errc()) return false;
  pos += static_cast<std::size_t>(p - begin);
  return true;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  return a == std::string::npos ? "" : s.substr(a, s.find_last_not_of(" \t") - a + 1);
}

// The first placeholder of a pattern: [pos, pos + len) and its zero-padded width.
struct Placeholder {
  std::size_t pos = std::string::npos, len = 0, width = 0;
};

Placeholder find_placeholder(const std::string& pattern) {
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] == '#') {
      const std::size_t end = pattern.find_first_not_of('#', i);
      const std::size_t len = (end == std::string::npos ? pattern.size() : end) - i;
      return {i, len, len};
    }
    if (pattern[i] == '%') {  // %d or %0Nd
      std::size_t j = i + 1;
      while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
      if (j < pattern.size() && pattern[j] == 'd') {
        // Digits past what any width needs stand for "too wide", never an overflow (stoul threw).
        const std::size_t ndigits = j - i - 1;
        std::size_t width = ndigits == 0 ? 1 : 0;
        for (std::size_t k = i + 1; k < j; ++k)
          width = std::min<std::size_t>(width * 10 + std::size_t(pattern[k] - '0'), kMaxFrameWidth + 1);
        return {i, j - i + 1, width};
      }
    }
  }
  return {};
}

}  // namespace

std::vector<int> parse_frame_range(const std::string& spec) {
  if (trim(spec).empty()) throw std::invalid_argument("frame range is empty");
  if (spec.find(':') != std::string::npos)
    throw std::invalid_argument("frame range '" + dl::excerpt(spec) + "': ':' is ambiguous, write 1-10x2");
  std::vector<int> frames;
  std::set<int> seen;
  std::size_t start = 0;
  long long count = 0;  // frames named so far, repeats included
  while (true) {
    const std::size_t comma = spec.find(',', start);
    const std::string raw = spec.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const std::string part = trim(raw);
    const auto bad = [&](const std::string& why) {
      return std::invalid_argument("frame range '" + dl::excerpt(spec) + "': '" + dl::excerpt(raw) + "' " + why);
    };
    // N, N-M or N-MxS; N and M may be negative ("-5--1").
    std::size_t pos = 0;
    int first = 0, last = 0, step = 1;
    if (!read_int(part, pos, first)) throw bad("is not N, N-M or N-MxS");
    last = first;
    if (pos < part.size()) {
      if (part[pos++] != '-' || !read_int(part, pos, last)) throw bad("is not N, N-M or N-MxS");
      if (pos < part.size()) {
        if (part[pos++] != 'x' || pos >= part.size() || part[pos] == '-' || !read_int(part, pos, step) ||
            pos != part.size())
          throw bad("is not N, N-M or N-MxS");
      }
    }
    if (last < first) throw bad("ends before it starts");
    if (step <= 0) throw bad("has a step of 0");
    count += (static_cast<long long>(last) - first) / step + 1;
    if (count > kMaxFrames)
      throw std::invalid_argument("frame range '" + dl::excerpt(spec) + "' has more than " + std::to_string(kMaxFrames) +
                                  " frames");
    for (long long f = first; f <= last; f += step)
      if (seen.insert(static_cast<int>(f)).second) frames.push_back(static_cast<int>(f));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return frames;
}

bool has_frame_placeholder(const std::string& pattern) {
  return find_placeholder(pattern).pos != std::string::npos;
}

void check_frame_pattern(const std::string& pattern) {
  const Placeholder ph = find_placeholder(pattern);
  if (ph.pos != std::string::npos && ph.width > kMaxFrameWidth)
    throw std::invalid_argument("'" + pattern.substr(ph.pos, std::min<std::size_t>(ph.len, 40)) +
                                (ph.len > 40 ? "...'" : "'") + " pads the frame number to more than " +
                                std::to_string(kMaxFrameWidth) + " digits");
}

std::string expand_frame_pattern(const std::string& pattern, int frame) {
  check_frame_pattern(pattern);
  const Placeholder ph = find_placeholder(pattern);
  if (ph.pos == std::string::npos) return pattern;
  std::string digits = std::to_string(frame < 0 ? -static_cast<long long>(frame) : frame);
  if (digits.size() < ph.width) digits.insert(0, ph.width - digits.size(), '0');
  return pattern.substr(0, ph.pos) + (frame < 0 ? "-" : "") + digits + pattern.substr(ph.pos + ph.len);
}

}  // namespace dlrender
