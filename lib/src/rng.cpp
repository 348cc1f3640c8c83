// PCG32 (O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient Statistically Good
// Algorithms for Random Number Generation"), seeded through the SplitMix64 finalizer.

#include <directlight/rng.h>

#include "sampling_math.h"

namespace dl {

using detail::mix64;

// Both inputs pass through the mixer: PCG's own seeding keeps nearby seeds and consecutive
// streams correlated for the first outputs, which statistical tests with Rng(seed, i) would see.
Rng::Rng(std::uint64_t seed, std::uint64_t stream) : state_(0), inc_((mix64(stream) << 1u) | 1u) {
  next_u32();
  state_ += mix64(seed);
  next_u32();
}

Rng Rng::for_sample(std::uint64_t seed, std::uint64_t pixel, std::uint64_t sample) {
  return Rng(mix64(seed ^ mix64(pixel + 0x9e3779b97f4a7c15ull)), mix64(sample ^ (seed << 1)));
}

std::uint32_t Rng::next_u32() {
  const std::uint64_t old = state_;
  state_ = old * 6364136223846793005ull + inc_;
  const auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
  const auto rot = static_cast<std::uint32_t>(old >> 59u);
  return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
}

float Rng::uniform() {
  // 24 random bits: every value is exactly representable and strictly below 1.
  return static_cast<float>(next_u32() >> 8) * 0x1p-24f;
}

}  // namespace dl
