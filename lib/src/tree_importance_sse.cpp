// The light tree's importance kernel for any x86-64 CPU (tree_importance.h): each 8-lane
// operation two SSE ones, the same floats as tree_importance_avx2.cpp's.

#include "tree_importance.h"

namespace dl::detail {

const ImportanceKernel tree_importance_sse = {importance_kernel, finish_kernel, weights_kernel, choose_kernel};

}  // namespace dl::detail
