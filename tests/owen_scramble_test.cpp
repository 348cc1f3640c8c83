// The Sobol sampler's many-value scramble (owen_scramble.h): the AVX2 entries, which the sampler
// takes where the CPU has AVX2, give the scalar definition's bits for every count (the masked
// last group of fewer than eight included), so that an image is the same on any x86-64 CPU; and
// Sobol's second dimension in shift-and-xor steps is its generator matrix's.

#include "owen_scramble.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

namespace {

using dl::detail::owen_scramble_avx2;

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Bit k of the result is bit 31 - k of x.
std::uint32_t reversed(std::uint32_t x) {
  std::uint32_t r = 0;
  for (int b = 0; b < 32; ++b) r |= ((x >> b) & 1u) << (31 - b);
  return r;
}

TEST(OwenScramble, SecondSobolDimensionIsItsGeneratorMatrix) {
  // Direction numbers of x + 1 (Bratley & Fox): v_0 = 2^31, v_j = v_{j-1} xor (v_{j-1} >> 1);
  // the value at index i is the xor of v_j over i's set bits, and the sampler works on it
  // bit-reversed.
  std::uint32_t v[32];
  v[0] = 0x80000000u;
  for (int j = 1; j < 32; ++j) v[j] = v[j - 1] ^ (v[j - 1] >> 1);
  std::mt19937 rng(20261225);
  for (int t = 0; t < 20000; ++t) {
    const std::uint32_t index = t < 1024 ? static_cast<std::uint32_t>(t) : rng();
    std::uint32_t value = 0;
    for (int j = 0; j < 32; ++j)
      if (index >> j & 1u) value ^= v[j];
    ASSERT_EQ(dl::detail::sobol1_reversed(index), reversed(value)) << "index " << index;
  }
}

TEST(OwenScramble, AvxEntriesGiveTheScalarBits) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
  std::mt19937 rng(20261226);
  int compared = 0;
  for (std::size_t n = 0; n <= 41; ++n) {
    for (int t = 0; t < 50; ++t) {
      std::vector<std::uint32_t> values(n), seeds(n), seeds_y(n);
      for (std::size_t k = 0; k < n; ++k) {
        values[k] = t == 0 ? 0u : (t == 1 ? 0xffffffffu : rng());
        seeds[k] = rng(), seeds_y[k] = rng();
      }
      // Sentinels past the end: a short last group must write nothing there.
      std::vector<float> scalar(2 * n + 8, -1.0f), avx(2 * n + 8, -1.0f);
      dl::detail::scramble_values(values.data(), seeds.data(), scalar.data(), n);
      owen_scramble_avx2.values(values.data(), seeds.data(), avx.data(), n);
      for (std::size_t k = 0; k < scalar.size(); ++k) {
        ASSERT_TRUE(same_bits(scalar[k], avx[k])) << "values, n " << n << ", lane " << k;
        if (k < n) {
          ASSERT_TRUE(scalar[k] >= 0.0f && scalar[k] < 1.0f);
        }
      }
      std::fill(scalar.begin(), scalar.end(), -1.0f);
      std::fill(avx.begin(), avx.end(), -1.0f);
      dl::detail::sobol01_values(values.data(), seeds.data(), seeds_y.data(), scalar.data(), n);
      owen_scramble_avx2.sobol01(values.data(), seeds.data(), seeds_y.data(), avx.data(), n);
      for (std::size_t k = 0; k < scalar.size(); ++k)
        ASSERT_TRUE(same_bits(scalar[k], avx[k])) << "sobol01, n " << n << ", lane " << k;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 42 * 50);
}

}  // namespace
