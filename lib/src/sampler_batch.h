#pragma once
// Sampler's methods for many samples at once (internal, for the render loop's batches): the same
// numbers to the bit as sample by sample, the seeds of a pixel's dimension computed once for all
// the samples of that pixel, and no call per sample.

#include <directlight/sampler.h>

#include <cstddef>
#include <cstdint>

namespace dl::detail {

struct SamplerBatch {
  // For each k < n: samplers[k].start_pixel_sample(pixel, first_index + k), then its first
  // dimension, get2d_paired_first() if `paired` else get2d(), into jitter[k]. All of one type
  // and seed.
  static void start(Sampler* samplers, std::size_t n, std::uint64_t pixel, std::uint32_t first_index,
                    bool paired, glm::vec2* jitter);
  // For each k < n: out[k] = samplers[which[k]]->get2d_paired().
  static void get2d_paired(Sampler* const* samplers, const std::uint32_t* which, std::size_t n,
                           glm::vec2* out);
  // For each k < n, in order: out[k] = samplers[which[k]]->get3d().
  static void get3d(Sampler* const* samplers, const std::uint32_t* which, std::size_t n, glm::vec3* out);
  // For each k < n: samplers[which[k]]->get2d_set() of `count` points into out[k * count, ...).
  static void get2d_set(Sampler* const* samplers, const std::uint32_t* which, std::size_t n,
                        std::size_t count, glm::vec2* out);

 private:
  // The seed h of a Sobol sampler's next dimension and mix64(h), kept for the next draw: a batch's
  // draws come in runs of one pixel's samples at one dimension.
  struct DimensionSeed {
    std::uint64_t pixel = 0, h = 0, mixed = 0;
    std::uint32_t dimension = 0;  // 0 is never drawn: no match at first
    void next(Sampler& s);
  };
};

}  // namespace dl::detail
