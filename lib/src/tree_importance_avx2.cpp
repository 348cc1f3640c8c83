// The light tree's importance kernel compiled with -mavx2 (lib/CMakeLists.txt): one instruction
// per 8-lane operation. light_tree.cpp calls it only where the CPU has AVX2; the floats are those
// of its SSE twin (tree_importance.h). This file includes nothing but that header.

#include "tree_importance.h"

namespace dl::detail {

const ImportanceKernel tree_importance_avx2 = {importance_kernel, finish_kernel, weights_kernel, choose_kernel};

}  // namespace dl::detail
