#pragma once
// The one exception type of libdirectlight. Loading and configuration throw it with a message that
// names the file, the element and what is wrong; hot paths (sampling, estimation) never throw.

#include <directlight/export.h>
#include <stdexcept>
#include <string>

namespace dl {

class DL_API Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace dl
