// Padded Owen-scrambled Sobol points (Burley 2020), and independent PCG32 numbers.

#include <directlight/sampler.h>

#include "sampler_batch.h"

#include "cpu_kernels.h"
#include "owen_scramble.h"
#include "sampling_math.h"
#include "strategy_names.h"

#include <algorithm>
#include <array>
#include <utility>

namespace dl {
namespace {

constexpr std::pair<SamplerType, std::string_view> kSamplerNames[] = {
    {SamplerType::Independent, "independent"}, {SamplerType::Sobol, "sobol"}};

using detail::permute_low_to_high;
using detail::reverse_bits;
using detail::scramble;

using detail::sobol1_reversed;

// Many values at once (owen_scramble.h): eight to an instruction where the CPU has AVX2.
const detail::OwenScramble scramble_many = detail::use_avx2_kernels()
                                               ? detail::owen_scramble_avx2
                                               : detail::OwenScramble{detail::scramble_values, detail::sobol01_values};
// The batches' stack buffers: at most this many values (or points) scrambled in one call.
constexpr std::size_t kScrambled = 128;

// Sobol's second, third and fourth dimensions, bit-reversed. Column j of a generator matrix is its
// direction number v_j (Bratley & Fox 1988): for the primitive polynomial x + 1, v_0 = 2^31 and
// v_j = v_{j-1} xor (v_{j-1} >> 1) (the Pascal matrix mod 2); for x^2 + x + 1, with m = 1, 3
// (Joe & Kuo's), v_0 = 2^31, v_1 = 3 * 2^30 and v_j = v_{j-1} xor v_{j-2} xor (v_{j-2} >> 2); for
// x^3 + x + 1, with m = 1, 3, 1, v_2 = 2^29 and v_j = v_{j-2} xor v_{j-3} xor (v_{j-3} >> 3).
// The third and fourth tabulated per byte of the index, so a point costs four lookups instead
// of a loop over 32 bits; the second is owen_scramble.h's sobol1_reversed, five shift-and-xor
// steps (they vectorize; the lookups do not). All kept bit-reversed because the scramble works
// on reversed bits.
constexpr std::array<std::uint32_t, 32> reversed_columns(std::array<std::uint32_t, 32> column) {
  for (std::uint32_t& c : column) {
    std::uint32_t r = 0;
    for (int b = 0; b < 32; ++b) r |= ((c >> b) & 1u) << (31 - b);
    c = r;
  }
  return column;
}
using ByteTables = std::array<std::array<std::uint32_t, 256>, 4>;
constexpr ByteTables byte_tables(const std::array<std::uint32_t, 32>& directions) {
  const std::array<std::uint32_t, 32> column = reversed_columns(directions);
  ByteTables t{};
  for (int b = 0; b < 4; ++b)
    for (std::uint32_t v = 0; v < 256; ++v)
      for (int k = 0; k < 8; ++k)
        if (v & (1u << k)) t[b][v] ^= column[8 * b + k];
  return t;
}
// sobol1_reversed is linear over GF(2), as the generator matrix is: equal on the 32 unit
// indices, it is equal everywhere.
constexpr bool sobol1_is_its_matrix() {
  std::array<std::uint32_t, 32> v{};
  v[0] = 0x80000000u;
  for (int j = 1; j < 32; ++j) v[j] = v[j - 1] ^ (v[j - 1] >> 1);
  const std::array<std::uint32_t, 32> column = reversed_columns(v);
  for (int j = 0; j < 32; ++j)
    if (sobol1_reversed(1u << j) != column[j]) return false;
  return true;
}
static_assert(sobol1_is_its_matrix());
constexpr ByteTables sobol2_tables() {
  std::array<std::uint32_t, 32> v{};
  v[0] = 0x80000000u;
  v[1] = 0xc0000000u;
  for (int j = 2; j < 32; ++j) v[j] = v[j - 1] ^ v[j - 2] ^ (v[j - 2] >> 2);
  return byte_tables(v);
}
constexpr ByteTables sobol3_tables() {
  std::array<std::uint32_t, 32> v{};
  v[0] = 0x80000000u;
  v[1] = 0xc0000000u;
  v[2] = 0x20000000u;
  for (int j = 3; j < 32; ++j) v[j] = v[j - 2] ^ v[j - 3] ^ (v[j - 3] >> 3);
  return byte_tables(v);
}
constexpr ByteTables kSobol2 = sobol2_tables(), kSobol3 = sobol3_tables();

[[gnu::always_inline]] inline std::uint32_t lookup(const ByteTables& t, std::uint32_t i) {
  return t[0][i & 255u] ^ t[1][(i >> 8) & 255u] ^ t[2][(i >> 16) & 255u] ^ t[3][i >> 24];
}

// The shuffled sample index from the bit-reversed one: an Owen scramble of the index itself.
[[gnu::always_inline]] inline std::uint32_t shuffle(std::uint32_t reversed_index, std::uint32_t seed) {
  return reverse_bits(permute_low_to_high(reversed_index, seed));
}

// Sobol's dimensions 0 and 1, or 2 and 3, at the shuffled index i, each Owen-scrambled with its
// own seed (from the dimension's h: h >> 32 and scramble_seed_y(h)). Sobol's first dimension at
// index i is reverse_bits(i): its bit-reversed value is i itself.
[[gnu::always_inline]] inline std::uint32_t scramble_seed_y(std::uint64_t h) {
  return static_cast<std::uint32_t>(detail::mix64(h));
}
[[gnu::always_inline]] inline glm::vec2 sobol01(std::uint32_t i, std::uint64_t h, std::uint32_t seed_y) {
  return {scramble(i, static_cast<std::uint32_t>(h >> 32)), scramble(sobol1_reversed(i), seed_y)};
}
[[gnu::always_inline]] inline glm::vec2 sobol23(std::uint32_t i, std::uint64_t h, std::uint32_t seed_y) {
  return {scramble(lookup(kSobol2, i), static_cast<std::uint32_t>(h >> 32)),
          scramble(lookup(kSobol3, i), seed_y)};
}
[[gnu::always_inline]] inline glm::vec2 sobol01(std::uint32_t i, std::uint64_t h) {
  return sobol01(i, h, scramble_seed_y(h));
}
[[gnu::always_inline]] inline glm::vec2 sobol23(std::uint32_t i, std::uint64_t h) {
  return sobol23(i, h, scramble_seed_y(h));
}

[[gnu::always_inline]] inline std::uint64_t pixel_seed(std::uint64_t seed, std::uint64_t pixel) {
  return detail::mix64(seed ^ detail::mix64(pixel + 0x9e3779b97f4a7c15ull));
}
// Every dimension of a pixel has its own seeds, so dimensions are independent of one another.
[[gnu::always_inline]] inline std::uint64_t dimension_seed(std::uint64_t pixel_seed, std::uint32_t dimension) {
  return detail::mix64(pixel_seed + 0xd1b54a32d192ed03ull * dimension);
}

}  // namespace

SamplerType parse_sampler_type(std::string_view name) {
  return detail::parse_name(kSamplerNames, name, "sampler");
}
std::string_view to_string(SamplerType t) { return detail::name_of(kSamplerNames, t); }

Sampler::Sampler(SamplerType type, std::uint64_t seed) : type_(type), seed_(seed), rng_(seed, 0) {}

Sampler::Sampler(Rng rng) : type_(SamplerType::Independent), seed_(0), rng_(rng) {}

void Sampler::start_pixel_sample(std::uint64_t pixel, std::uint32_t index) {
  if (type_ == SamplerType::Independent) {
    rng_ = Rng::for_sample(seed_, pixel, index);
    return;
  }
  pixel_seed_ = pixel_seed(seed_, pixel);
  reversed_index_ = reverse_bits(index);
  dimension_ = 0;
  first_is_2d_ = false;
  first_is_paired_ = false;
}

std::uint64_t Sampler::dimension_seed() { return dl::dimension_seed(pixel_seed_, ++dimension_); }

// A dimension shuffles the sample index (a nested scramble of its bits: the first 2^m indices
// stay one aligned block of the sequence, a (0, m, 2)-net), then Owen-scrambles the Sobol points
// there. The first Sobol dimension at index i is reverse_bits(i), so its bit-reversed value is i.
float Sampler::get1d() {
  if (type_ == SamplerType::Independent) return rng_.uniform();
  const std::uint64_t h = dimension_seed();
  const std::uint32_t i = shuffle(reversed_index_, static_cast<std::uint32_t>(h));
  return scramble(i, static_cast<std::uint32_t>(h >> 32));
}

// This dimension's shuffled index; a 2D first dimension's is kept, for the pairings after it.
std::uint32_t Sampler::index_2d(std::uint64_t h, bool paired) {
  const std::uint32_t i = shuffle(reversed_index_, static_cast<std::uint32_t>(h));
  if (dimension_ == 1) {
    first_index_ = i;
    first_is_2d_ = true;
    first_is_paired_ = paired;
  }
  return i;
}

glm::vec2 Sampler::get2d() {
  if (type_ == SamplerType::Independent) return rng_.uniform2();
  const std::uint64_t h = dimension_seed();
  return sobol01(index_2d(h, false), h);
}

// Sobol's dimensions 2 and 3 at the first dimension's shuffled index: with it, 4D Sobol points,
// each dimension Owen-scrambled with its own seed.
glm::vec2 Sampler::get2d_with_first() {
  if (type_ == SamplerType::Independent || !first_is_2d_) return get2d();
  if (first_is_paired_) return get2d_paired();
  return sobol23(first_index_, dimension_seed());
}

glm::vec2 Sampler::get2d_paired_first() {
  if (type_ == SamplerType::Independent) return get2d();
  const std::uint64_t h = dimension_seed();
  return sobol23(index_2d(h, true), h);
}

glm::vec2 Sampler::get2d_paired() {
  if (type_ == SamplerType::Independent || !first_is_paired_) return get2d();
  return sobol01(first_index_, dimension_seed());
}

// The shuffled index is the pixel's block of the sequence; times n, in 32 bits: for n = 2^s the
// block's top s bits drop and it stays an aligned block, else it stays a run of consecutive
// points modulo 2^32 (each point uniform either way: the scramble).
void Sampler::get2d_set(std::span<glm::vec2> out) {
  if (type_ == SamplerType::Independent) {
    for (glm::vec2& u : out) u = rng_.uniform2();
    return;
  }
  const std::uint64_t h = dimension_seed();
  const auto n = static_cast<std::uint32_t>(out.size());
  const std::uint32_t first = shuffle(reversed_index_, static_cast<std::uint32_t>(h)) * n;
  // sobol01(first + j, h) for every j, scrambled together.
  const auto seed_x = static_cast<std::uint32_t>(h >> 32), seed_y = scramble_seed_y(h);
  std::uint32_t index[kScrambled], seeds_x[kScrambled], seeds_y[kScrambled];
  for (std::uint32_t j0 = 0; j0 < n; j0 += kScrambled) {
    const std::uint32_t m = std::min<std::uint32_t>(kScrambled, n - j0);
    for (std::uint32_t j = 0; j < m; ++j) index[j] = first + j0 + j, seeds_x[j] = seed_x, seeds_y[j] = seed_y;
    scramble_many.sobol01(index, seeds_x, seeds_y, reinterpret_cast<float*>(out.data() + j0), m);
  }
}

glm::vec3 Sampler::get3d() {
  if (type_ == SamplerType::Independent) {
    const float x = rng_.uniform();
    const glm::vec2 yz = rng_.uniform2();
    return {x, yz.x, yz.y};
  }
  const std::uint64_t h = dimension_seed(), h2 = detail::mix64(h);
  const std::uint32_t i = shuffle(reversed_index_, static_cast<std::uint32_t>(h));
  return {scramble(i, static_cast<std::uint32_t>(h >> 32)),
          scramble(sobol1_reversed(i), static_cast<std::uint32_t>(h2)),
          scramble(lookup(kSobol2, i), static_cast<std::uint32_t>(h2 >> 32))};
}

namespace detail {

// What the methods above do sample by sample, with the seeds of a pixel's dimension computed once
// for all its samples (they depend on the pixel and the dimension alone) and no call per sample:
// the same numbers to the bit.
void SamplerBatch::start(Sampler* samplers, std::size_t n, std::uint64_t pixel,
                         std::uint32_t first_index, bool paired, glm::vec2* jitter) {
  if (n == 0) return;
  if (samplers[0].type_ == SamplerType::Independent) {
    for (std::size_t k = 0; k < n; ++k) {
      samplers[k].start_pixel_sample(pixel, first_index + static_cast<std::uint32_t>(k));
      jitter[k] = samplers[k].get2d();
    }
    return;
  }
  const std::uint64_t ps = pixel_seed(samplers[0].seed_, pixel);
  const std::uint64_t h = dl::dimension_seed(ps, 1);
  const auto seed_x = static_cast<std::uint32_t>(h >> 32), seed_y = scramble_seed_y(h);
  std::uint32_t values[kScrambled], seeds[kScrambled], seeds_x[kScrambled / 2], seeds_y[kScrambled / 2];
  for (std::size_t k0 = 0; k0 < n; k0 += kScrambled / 2) {
    const std::size_t m = std::min(kScrambled / 2, n - k0);
    for (std::size_t k = 0; k < m; ++k) {
      Sampler& s = samplers[k0 + k];
      s.pixel_seed_ = ps;
      s.reversed_index_ = reverse_bits(first_index + static_cast<std::uint32_t>(k0 + k));
      s.dimension_ = 1;
      const std::uint32_t i = shuffle(s.reversed_index_, static_cast<std::uint32_t>(h));
      s.first_index_ = i;
      s.first_is_2d_ = true;
      s.first_is_paired_ = paired;
      // sobol23(i, h, seed_y) or sobol01(i, h, seed_y), scrambled together below.
      if (paired) {
        values[2 * k] = lookup(kSobol2, i), seeds[2 * k] = seed_x;
        values[2 * k + 1] = lookup(kSobol3, i), seeds[2 * k + 1] = seed_y;
      } else {
        values[k] = i, seeds_x[k] = seed_x, seeds_y[k] = seed_y;
      }
    }
    float* out = reinterpret_cast<float*>(jitter + k0);
    if (paired)
      scramble_many.values(values, seeds, out, 2 * m);
    else
      scramble_many.sobol01(values, seeds_x, seeds_y, out, m);
  }
}

void SamplerBatch::DimensionSeed::next(Sampler& s) {
  const std::uint32_t d = ++s.dimension_;
  if (d == dimension && s.pixel_seed_ == pixel) return;
  dimension = d;
  pixel = s.pixel_seed_;
  h = dl::dimension_seed(pixel, d);
  mixed = detail::mix64(h);
}

void SamplerBatch::get2d_paired(Sampler* const* samplers, const std::uint32_t* which, std::size_t n,
                                glm::vec2* out) {
  DimensionSeed seed;
  std::uint32_t index[kScrambled], seeds_x[kScrambled], seeds_y[kScrambled];
  bool scalar[kScrambled];
  for (std::size_t k0 = 0; k0 < n; k0 += kScrambled) {
    const std::size_t m = std::min(kScrambled, n - k0);
    for (std::size_t k = 0; k < m; ++k) {
      Sampler& s = *samplers[which[k0 + k]];
      // A first dimension keeps its index (index_2d): drawn by get2d() below, as are independent
      // numbers.
      scalar[k] = s.type_ == SamplerType::Independent || s.dimension_ == 0;
      if (scalar[k]) {
        index[k] = seeds_x[k] = seeds_y[k] = 0;
        continue;
      }
      seed.next(s);
      // sobol01 at the first dimension's index where paired, else at this dimension's shuffled
      // index (get2d()), scrambled together below.
      index[k] = s.first_is_paired_ ? s.first_index_
                                    : shuffle(s.reversed_index_, static_cast<std::uint32_t>(seed.h));
      seeds_x[k] = static_cast<std::uint32_t>(seed.h >> 32);
      seeds_y[k] = static_cast<std::uint32_t>(seed.mixed);  // scramble_seed_y(h)
    }
    scramble_many.sobol01(index, seeds_x, seeds_y, reinterpret_cast<float*>(out + k0), m);
    for (std::size_t k = 0; k < m; ++k)
      if (scalar[k]) out[k0 + k] = samplers[which[k0 + k]]->get2d();
  }
}

void SamplerBatch::get3d(Sampler* const* samplers, const std::uint32_t* which, std::size_t n, glm::vec3* out) {
  DimensionSeed seed;
  std::uint32_t index[kScrambled], seeds_x[kScrambled], seeds_y[kScrambled], z[kScrambled], seeds_z[kScrambled];
  float xy[2 * kScrambled], zs[kScrambled];
  for (std::size_t k0 = 0; k0 < n; k0 += kScrambled) {
    const std::size_t m = std::min(kScrambled, n - k0);
    for (std::size_t k = 0; k < m; ++k) {
      Sampler& s = *samplers[which[k0 + k]];
      if (s.type_ == SamplerType::Independent) {
        out[k0 + k] = s.get3d();
        index[k] = seeds_x[k] = seeds_y[k] = z[k] = seeds_z[k] = 0;
        continue;
      }
      seed.next(s);
      // get3d()'s numbers, scrambled together below: sobol01 and the third dimension.
      const std::uint32_t i = shuffle(s.reversed_index_, static_cast<std::uint32_t>(seed.h));
      index[k] = i, seeds_x[k] = static_cast<std::uint32_t>(seed.h >> 32), seeds_y[k] = static_cast<std::uint32_t>(seed.mixed);
      z[k] = lookup(kSobol2, i), seeds_z[k] = static_cast<std::uint32_t>(seed.mixed >> 32);
    }
    scramble_many.sobol01(index, seeds_x, seeds_y, xy, m);
    scramble_many.values(z, seeds_z, zs, m);
    for (std::size_t k = 0; k < m; ++k)
      if (samplers[which[k0 + k]]->type_ != SamplerType::Independent) out[k0 + k] = {xy[2 * k], xy[2 * k + 1], zs[k]};
  }
}

void SamplerBatch::get2d_set(Sampler* const* samplers, const std::uint32_t* which, std::size_t n,
                             std::size_t count, glm::vec2* out) {
  DimensionSeed seed;
  std::uint32_t index[kScrambled], seeds_x[kScrambled], seeds_y[kScrambled];
  std::size_t filled = 0;  // points gathered in the arrays, from out + begin
  glm::vec2* begin = out;
  const auto flush = [&] {
    scramble_many.sobol01(index, seeds_x, seeds_y, reinterpret_cast<float*>(begin), filled);
    begin += filled;
    filled = 0;
  };
  const auto c = static_cast<std::uint32_t>(count);
  for (std::size_t k = 0; k < n; ++k) {
    Sampler& s = *samplers[which[k]];
    if (s.type_ == SamplerType::Independent) {
      flush();
      s.get2d_set(std::span<glm::vec2>(begin, count));
      begin += count;
      continue;
    }
    seed.next(s);
    // get2d_set()'s points sobol01(first + j, h), scrambled together.
    const std::uint32_t first = shuffle(s.reversed_index_, static_cast<std::uint32_t>(seed.h)) * c;
    for (std::uint32_t j = 0; j < c; ++j) {
      if (filled == kScrambled) flush();
      index[filled] = first + j, seeds_x[filled] = static_cast<std::uint32_t>(seed.h >> 32);
      seeds_y[filled++] = static_cast<std::uint32_t>(seed.mixed);  // scramble_seed_y(h)
    }
  }
  flush();
}

}  // namespace detail

}  // namespace dl
