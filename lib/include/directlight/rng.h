#pragma once
// Deterministic random numbers. A render draws every sample's numbers from a PCG32 generator
// seeded by (seed, pixel, sample index), so an image does not depend on the thread count or on the
// order in which pixels are visited. Sampling routines never own a generator: they take u.

#include <directlight/export.h>
#include <glm/glm.hpp>

#include <cstdint>

namespace dl {

class DL_API Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream);

  // The generator of one sample of one pixel.
  static Rng for_sample(std::uint64_t seed, std::uint64_t pixel, std::uint64_t sample);

  std::uint32_t next_u32();
  float uniform();                      // in [0, 1)
  glm::vec2 uniform2() { float a = uniform(); return {a, uniform()}; }

 private:
  std::uint64_t state_;
  std::uint64_t inc_;
};

}  // namespace dl
