#pragma once
// The numbers of a render's samples, dimension by dimension. A pixel's sample k starts with
// start_pixel_sample(pixel, k); then every get1d()/get2d()/get3d() is the next dimension, in the
// order the renderer asks: the pixel jitter (2D), then the estimator's (direct_lighting.h: the
// sun's points (one get2d_set() of its rays); for each shadow ray of the union, the luminaire
// choice and the point on it together (3D); per-light, each luminaire's points in order (2D
// each); then, with MIS at a glossy point, each BSDF sample's direction (2D each)). A lone sun
// ray's point is 2D, at a Lambertian point get2d_with_first(): stratified with the jitter.
// Per-light from 32 spp, the jitter is get2d_paired_first() and each luminaire's point at a
// Lambertian point get2d_paired(). Both kinds are deterministic in (seed, pixel, k, dimension),
// so an image does not depend on the thread count.
//
//   independent  every number from PCG32, seeded by (seed, pixel, k): the Rng of rng.h.
//   sobol        Owen-scrambled Sobol points, padded (Burley 2020, "Practical Hash-based Owen
//                Scrambling"): each dimension of a pixel is its own shuffled, scrambled copy of
//                Sobol's first one, two or three dimensions, so every 2D dimension of a pixel's
//                first 2^m samples is a (0, m, 2)-net (one point in each elementary interval of
//                area 2^-m), every 1D one is stratified, and a 3D one's pairs are (0, m, 2)-
//                and (1, m, 2)-nets. Any spp works; powers of two stratify best.
//
// A Sampler is a small value: one per thread, never shared. The sample variance of a pixel's
// sobol samples overestimates the variance of its mean (the points are not independent).

#include <directlight/export.h>
#include <directlight/rng.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <string_view>

namespace dl {

namespace detail {
struct SamplerBatch;  // the render loop's samplers, many at once (internal)
}

enum class SamplerType { Independent, Sobol };

DL_API SamplerType parse_sampler_type(std::string_view name);  // "independent", "sobol"
DL_API std::string_view to_string(SamplerType t);

class DL_API Sampler {
 public:
  Sampler(SamplerType type, std::uint64_t seed);
  // Independent numbers drawn from `rng` in order, with no pixels: for one's own loops and tests.
  // start_pixel_sample reseeds it like the independent kind.
  explicit Sampler(Rng rng);

  SamplerType type() const { return type_; }

  // Start sample `index` of pixel `pixel` (any 64-bit id, e.g. y * width + x) at dimension 0.
  void start_pixel_sample(std::uint64_t pixel, std::uint32_t index);

  float get1d();      // in [0, 1)
  glm::vec2 get2d();  // in [0, 1)^2
  // The next 2D dimension in [0, 1)^2, stratified together with the sample's first dimension
  // if that was a get2d() (the pixel jitter in render()): sobol takes Sobol's dimensions 2 and 3 at the first one's
  // index, so that the two form 4D Owen-scrambled Sobol points. Its own 2D projection is then
  // not a (0, m, 2)-net, but what depends on both (a shadow's edge crossing the pixel, seen
  // through each point of a luminaire) is stratified in 4D. independent: get2d().
  glm::vec2 get2d_with_first();
  // The other pairing, for many luminaires: a first dimension (the pixel jitter) on Sobol's
  // dimensions 2 and 3 at its own shuffled index, and after it each get2d_paired() on Sobol's 0
  // and 1 at that index, scrambled with its own seeds. Every get2d_paired() dimension is then a
  // (0, m, 2)-net of its own and forms 4D Sobol points with the jitter, whose own projection is a
  // (0, m, 2)-net only for some m: a pixel's footprint is stratified less well than by get2d().
  // get2d_paired() without a get2d_paired_first() first dimension, and independent numbers:
  // get2d(). (get2d_with_first() after get2d_paired_first() is get2d_paired().)
  glm::vec2 get2d_paired_first();
  glm::vec2 get2d_paired();
  glm::vec3 get3d();  // in [0, 1)^3
  // The next 2D dimension as a set of out.size() points per sample, for a luminaire sampled
  // several times per estimate (the sun's rays, sun+union): sobol takes points k n + j, j < n, of
  // one Owen-scrambled 2D Sobol dimension for the pixel's sample k (shuffled), so that a pixel's
  // spp x n points are consecutive points of the sequence (for powers of two an aligned block,
  // a (0, m, 2)-net) and each sample's n are an aligned block of them (a net of their own when
  // n is a power of two).
  // independent: out.size() x get2d()'s numbers.
  void get2d_set(std::span<glm::vec2> out);

 private:
  friend struct detail::SamplerBatch;
  std::uint64_t dimension_seed();
  std::uint32_t index_2d(std::uint64_t h, bool paired);

  SamplerType type_;
  std::uint64_t seed_;
  std::uint64_t pixel_seed_ = 0;
  std::uint32_t reversed_index_ = 0;  // the sample index, bit-reversed
  std::uint32_t dimension_ = 0;
  std::uint32_t first_index_ = 0;  // the first dimension's shuffled index (get2d_with_first)
  bool first_is_2d_ = false;
  bool first_is_paired_ = false;  // the first dimension was get2d_paired_first()
  Rng rng_;
};

}  // namespace dl
