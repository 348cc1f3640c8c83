#pragma once
// The one exception type of libdirectlight. Loading and configuration throw it with a message that
// names the file, the element and what is wrong; hot paths (sampling, estimation) never throw.

#include <directlight/export.h>

#include <cstddef>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>

namespace dl {

class DL_API Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Input text as a message echoes it: control characters escaped (\n, \t, \xNN) and cut to
// `max_chars` with "...", so that a 50 MB key or a name with a newline still makes one short line.
inline std::string excerpt(std::string_view text, std::size_t max_chars = 80) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (out.size() >= max_chars) {
      // Do not stop inside a UTF-8 sequence.
      while (!out.empty() && (static_cast<unsigned char>(out.back()) & 0xC0) == 0x80) out.pop_back();
      if (!out.empty() && static_cast<unsigned char>(out.back()) >= 0xC0) out.pop_back();
      return out + "...";
    }
    const auto c = static_cast<unsigned char>(text[i]);
    if (c == '\n') out += "\\n";
    else if (c == '\r') out += "\\r";
    else if (c == '\t') out += "\\t";
    else if (c < 0x20 || c == 0x7F) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", c);
      out += hex;
    } else {
      out.push_back(static_cast<char>(c));
    }
  }
  return out;
}

}  // namespace dl
