#pragma once
// Which of the library's SIMD kernels this process runs (internal): the light tree's importances
// (tree_importance.h) and the Sobol sampler's scrambles (owen_scramble.h) each have an AVX2
// kernel and one for any x86-64 CPU, which give the same bits. The AVX2 ones run where the CPU
// has AVX2, unless the environment sets DIRECTLIGHT_KERNELS=sse: then the others, so that one
// machine can check that both render the same image (tests/defaults_test.cpp), or time them.

namespace dl::detail {

// Decided once per process, at the first call.
bool use_avx2_kernels();

}  // namespace dl::detail
