#include "cpu_kernels.h"

#include <cstdlib>
#include <string_view>

namespace dl::detail {

bool use_avx2_kernels() {
  static const bool avx2 = [] {
    const char* forced = std::getenv("DIRECTLIGHT_KERNELS");
    if (forced && std::string_view(forced) == "sse") return false;
    __builtin_cpu_init();  // may run in another library's static initializer, before libgcc's own
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return avx2;
}

}  // namespace dl::detail
