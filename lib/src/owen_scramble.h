#pragma once
// The Sobol sampler's Owen scramble (internal; sampler.cpp): the scalar definition, and an AVX2
// kernel of it for many values at once, eight to an instruction.
//
// Scrambling is most of the sampler's cost (the sun's stratified sets, the batches' jitter and
// per-light points), and its steps are 32-bit integer multiplications and bit permutations that
// baseline x86-64 (SSE2: no 32-bit lane multiplication, no byte shuffle) cannot do in lanes. So
// the many-value entry is compiled twice: here for any x86-64 CPU, value by value, and in
// owen_scramble_avx2.cpp with -mavx2, which sampler.cpp takes where the CPU has AVX2. Integer
// steps and an exact conversion: the same bits either way. As in tree_importance.h, everything
// here has internal linkage and the AVX2 file includes nothing else, so that no AVX2 instruction
// reaches a caller through a function the linker could share.

#include <immintrin.h>

#include <cstddef>
#include <cstdint>

namespace dl::detail {
namespace {

// Everything below runs a few times per sample: always inlined.
[[gnu::always_inline]] inline std::uint32_t reverse_bits(std::uint32_t x) {
  x = __builtin_bswap32(x);
  x = ((x & 0x0f0f0f0fu) << 4) | ((x >> 4) & 0x0f0f0f0fu);
  x = ((x & 0x33333333u) << 2) | ((x >> 2) & 0x33333333u);
  return ((x & 0x55555555u) << 1) | ((x >> 1) & 0x55555555u);
}

// A random bijection of 32-bit words in which bit k of the result depends only on bits 0..k of
// x (Laine & Karras 2011's form, with the constants of Vegdahl's improved hash): every step is
// an addition, a multiplication by an odd number, or an xor with a multiple by an even one. On
// bit-reversed values it is therefore a nested uniform (Owen) scramble: the digit of the
// result at each level depends only on the digits above it. Word: std::uint32_t, or a vector
// of them (the AVX2 kernel's lanes: the same steps).
template <typename Word>
[[gnu::always_inline]] inline Word permute_low_to_high(Word x, Word seed) {
  x ^= x * 0x3d20adeau;
  x += seed;
  x *= (seed >> 16) | 1u;
  x ^= x * 0x05526c56u;
  x ^= x * 0x53a22864u;
  return x;
}

// The Owen-scrambled value, in [0, 1), of a Sobol point given bit-reversed. 24 bits, so that
// every value is exactly a float below 1 (2^24 samples keep their strata).
[[gnu::always_inline]] inline float scramble(std::uint32_t reversed, std::uint32_t seed) {
  return static_cast<float>(reverse_bits(permute_low_to_high(reversed, seed)) >> 8) * 0x1p-24f;
}

// Sobol's second dimension bit-reversed at the bit-reversed index i (its first is i itself).
// Its generator matrix is Pascal's mod 2: bit-reversed, column j has bit k set iff k's bits are
// a subset of j's (Lucas), so bit k of the value is the parity of i's set bits at the supersets
// of k, a superset sum over the five bits of a bit position: five shift-and-xor steps. Word as
// for permute_low_to_high.
template <typename Word>
[[gnu::always_inline]] constexpr Word sobol1_reversed(Word i) {
  i ^= (i >> 1) & 0x55555555u;
  i ^= (i >> 2) & 0x33333333u;
  i ^= (i >> 4) & 0x0f0f0f0fu;
  i ^= (i >> 8) & 0x00ff00ffu;
  i ^= (i >> 16) & 0x0000ffffu;
  return i;
}

#if defined(__AVX2__)
// Eight values at a time; a short last group through masked loads and stores (its spare lanes
// neither read nor written).
template <typename Body>
[[gnu::always_inline]] inline void in_eights(std::size_t n, Body&& body) {
  for (std::size_t k = 0; k < n; k += 8) body(k, n - k < 8 ? int(n - k) : 8);
}
[[gnu::always_inline]] inline __m256i first_lanes(int m) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(m), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}
[[gnu::always_inline]] inline __m256i load8(const std::uint32_t* p, int m) {
  if (m == 8) return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  return _mm256_maskload_epi32(reinterpret_cast<const int*>(p), first_lanes(m));
}
[[gnu::always_inline]] inline void store8(__m256 v, float* p, int m) {
  if (m == 8) return _mm256_storeu_ps(p, v);
  _mm256_maskstore_ps(p, first_lanes(m), v);
}
// scramble() in eight lanes.
using u8 = std::uint32_t __attribute__((vector_size(32)));
[[gnu::always_inline]] inline __m256 scramble8(__m256i reversed, __m256i seeds) {
  const u8 x = permute_low_to_high(u8(reversed), u8(seeds));
  // Each byte's bits reversed by two lookups of its nibbles, then the bytes of each value.
  const __m256i reverse_nibble = _mm256_setr_epi8(0x0, 0x8, 0x4, 0xc, 0x2, 0xa, 0x6, 0xe, 0x1, 0x9, 0x5, 0xd, 0x3, 0xb, 0x7, 0xf,
                                                  0x0, 0x8, 0x4, 0xc, 0x2, 0xa, 0x6, 0xe, 0x1, 0x9, 0x5, 0xd, 0x3, 0xb, 0x7, 0xf);
  const __m256i reverse_bytes = _mm256_setr_epi8(3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12,
                                                 3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12);
  const __m256i nibble = _mm256_set1_epi8(0x0f);
  const __m256i low = _mm256_shuffle_epi8(reverse_nibble, _mm256_and_si256(__m256i(x), nibble));
  const __m256i high = _mm256_shuffle_epi8(reverse_nibble, _mm256_and_si256(_mm256_srli_epi16(__m256i(x), 4), nibble));
  const __m256i bits = _mm256_or_si256(_mm256_slli_epi16(low, 4), high);  // low < 16: no carry
  const __m256i value = _mm256_srli_epi32(_mm256_shuffle_epi8(bits, reverse_bytes), 8);
  return _mm256_mul_ps(_mm256_cvtepi32_ps(value), _mm256_set1_ps(0x1p-24f));
}
#endif

// out[k] = scramble(reversed[k], seeds[k]) for k < n.
[[maybe_unused]] void scramble_values(const std::uint32_t* reversed, const std::uint32_t* seeds, float* out,
                                      std::size_t n) {
#if defined(__AVX2__)
  in_eights(n, [&](std::size_t k, int m) {
    store8(scramble8(load8(reversed + k, m), load8(seeds + k, m)), out + k, m);
  });
#else
  for (std::size_t k = 0; k < n; ++k) out[k] = scramble(reversed[k], seeds[k]);
#endif
}

// Sobol's dimensions 0 and 1 at the shuffled indices i[k], scrambled with seed_x[k] and seed_y[k],
// into out[2k] and out[2k + 1], for k < n.
[[maybe_unused]] void sobol01_values(const std::uint32_t* i, const std::uint32_t* seed_x, const std::uint32_t* seed_y,
                                     float* out, std::size_t n) {
#if defined(__AVX2__)
  in_eights(n, [&](std::size_t k, int m) {
    const __m256i index = load8(i + k, m);
    const __m256i y = __m256i(sobol1_reversed(u8(index)));
    const __m256 sx = scramble8(index, load8(seed_x + k, m)), sy = scramble8(y, load8(seed_y + k, m));
    // Interleaved: x0 y0 x1 y1 x4 y4 x5 y5 and x2 y2 x3 y3 x6 y6 x7 y7, then their halves.
    const __m256 lo = _mm256_unpacklo_ps(sx, sy), hi = _mm256_unpackhi_ps(sx, sy);
    store8(_mm256_permute2f128_ps(lo, hi, 0x20), out + 2 * k, 2 * (m < 4 ? m : 4));
    if (m > 4) store8(_mm256_permute2f128_ps(lo, hi, 0x31), out + 2 * k + 8, 2 * (m - 4));
  });
#else
  for (std::size_t k = 0; k < n; ++k) {
    out[2 * k] = scramble(i[k], seed_x[k]);
    out[2 * k + 1] = scramble(sobol1_reversed(i[k]), seed_y[k]);
  }
#endif
}

}  // namespace

// The many-value entries (sampler.cpp takes owen_scramble_avx2 only where the CPU has AVX2).
struct OwenScramble {
  void (*values)(const std::uint32_t* reversed, const std::uint32_t* seeds, float* out, std::size_t n);
  void (*sobol01)(const std::uint32_t* i, const std::uint32_t* seed_x, const std::uint32_t* seed_y, float* out,
                  std::size_t n);
};
extern const OwenScramble owen_scramble_avx2;

}  // namespace dl::detail
