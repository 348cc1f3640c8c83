// The Sobol sampler's many-value Owen scramble compiled with -mavx2 (lib/CMakeLists.txt): eight
// values to an instruction. sampler.cpp calls it only where the CPU has AVX2; the bits are those
// of the scalar definition (owen_scramble.h). This file includes nothing but that header.

#include "owen_scramble.h"

namespace dl::detail {

const OwenScramble owen_scramble_avx2 = {scramble_values, sobol01_values};

}  // namespace dl::detail
