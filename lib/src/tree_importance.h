#pragma once
// The light tree's nodes and their children's importances, eight children at once (internal;
// light_tree.cpp's comment says what the importance bounds).
//
// 8-wide nodes below the two 4-wide top levels make the descent of N luminaires about
// 2 + log8(N / 16) levels instead of log4 N (each a chain: the node's load, its importances,
// the choice, the next node), and on a CPU with AVX2 each 8-lane operation is one instruction.
// This header's kernel is compiled
// twice: in light_tree.cpp for any x86-64 CPU (each 8-lane operation then two SSE ones) and in
// tree_importance_avx2.cpp with -mavx2, which the tree calls where the CPU has AVX2. Both do the
// same IEEE single-precision operations lane by lane, in the same order, and neither is
// compiled with FMA contraction (-mavx2 has no FMA): the importances, the choices and the images
// are the same to the bit on any x86-64 CPU. So that no AVX2 instruction can reach a caller on
// a CPU without it, every function here has internal linkage (an inline function with external
// linkage compiled with -mavx2 could be the copy the linker keeps for every caller), and the
// kernel uses nothing from other headers but the compiler's intrinsics.

#include <immintrin.h>

#include <cstdint>

// The 8-lane helpers return vectors of 32 bytes, which without AVX the ABI passes in memory:
// they are always inlined, and no 8-lane vector crosses a call by value (the kernel's entries
// take references), so the ABI never applies. GCC warns at the end of the includer's file: the
// pragma is not popped.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace dl::detail {

inline constexpr int kTreeWidth = 8;
using f8 = float __attribute__((vector_size(32)));
using m8 = std::int32_t __attribute__((vector_size(32)));
using d4 = double __attribute__((vector_size(32)));
using md4 = std::int64_t __attribute__((vector_size(32)));
// The share of a parent's probability each possible child keeps however unimportant: small, as
// it compounds over the levels (0.99^8 of the mass follows the importances at 10^6 luminaires).
// visibility_grid.h's kTreeDescentFloor, which the fit uses; light_tree.cpp checks they agree.
inline constexpr float kDescentFloorF = 0.01f;
inline constexpr float kDescentKeep = 0.99f;  // float(1 - kTreeDescentFloor)

// A node of the 8-wide tree: the bounds of up to eight children (light_tree.cpp's binary Node's
// fields, one lane each), read by one evaluation. Lanes past `width` are zero.
struct alignas(64) WideNode {
  f8 cx, cy, cz;                  // the centre of the box of the child's luminaires' points
  f8 radius;                      // of the box's bounding sphere, |half|
  f8 hx, hy, hz;                  // the box's half extent
  f8 intensity;                   // luminance, W sr^-1: summed peak intensities
  f8 ax, ay, az;                  // unit axis of the normal cone
  f8 cos_spread, sin_spread;      // of the cone's half angle: cos -1 is every direction
  f8 exponent;                    // the smallest cos^m exponent of the child's emission
  m8 two_sided;                   // -1 where some luminaire of the child emits both ways
  std::uint32_t child[kTreeWidth];   // interior: a WideNode; cluster: its first in order_, or
                                     // a cluster of one: its luminaire
  std::uint16_t count[kTreeWidth];   // cluster: number of luminaires; 0: interior
  std::uint8_t width = 0;         // lanes in use, the first ones
  bool any_exponent = false;      // some lane's exponent is not 0 (cos^m emission)
  std::int16_t weights = -1;      // the first of its lanes' visibility weights; -1: none
};

// The shading point, its normal, and the BRDF's bound: its diffuse part and the lobe's peak
// (diffuse + specular). The kernel splats them (a broadcast costs what a load does). Not the
// public dl::ShadingPoint: what the importance reads of one.
struct ImportancePoint {
  float px, py, pz, nx, ny, nz;
  float diffuse = 1.0f, peak = 1.0f;
};

// The choice among a node's lanes: lane k has the probability w[k] / total.
struct LaneWeights {
  f8 w;
  float total;
};
// The lane that takes a point of [lo, lo + range): its weight, the weights of the lanes before
// it, and their total.
struct LaneChoice {
  int lane;
  float weight, before, total;
};

// What the kernel leaves for the lanes it cannot finish alone (cos^m emission, a Phong lobe):
// the falloff before its power, and the child's direction and angular radius seen from x.
struct ImportanceParts {
  f8 near, falloff, receive, inv_distance, dx, dy, dz, cos_b, sin_b;
  m8 inside, impossible;
};

namespace {

[[gnu::always_inline]] inline f8 splat8(float x) { return f8{x, x, x, x, x, x, x, x}; }
[[gnu::always_inline]] inline f8 sqrt8(f8 x) {
#if defined(__AVX2__)
  return _mm256_sqrt_ps(x);
#else
  const __m128 lo = _mm_sqrt_ps(__m128(__builtin_shufflevector(x, x, 0, 1, 2, 3)));
  const __m128 hi = _mm_sqrt_ps(__m128(__builtin_shufflevector(x, x, 4, 5, 6, 7)));
  return __builtin_shufflevector(lo, hi, 0, 1, 2, 3, 4, 5, 6, 7);
#endif
}
// a > b ? a : b, b where either is NaN, as one instruction (GCC does not always see it).
[[gnu::always_inline]] inline f8 max8(f8 a, f8 b) {
#if defined(__AVX2__)
  return _mm256_max_ps(a, b);
#else
  const __m128 lo = _mm_max_ps(__m128(__builtin_shufflevector(a, a, 0, 1, 2, 3)),
                               __m128(__builtin_shufflevector(b, b, 0, 1, 2, 3)));
  const __m128 hi = _mm_max_ps(__m128(__builtin_shufflevector(a, a, 4, 5, 6, 7)),
                               __m128(__builtin_shufflevector(b, b, 4, 5, 6, 7)));
  return __builtin_shufflevector(lo, hi, 0, 1, 2, 3, 4, 5, 6, 7);
#endif
}
[[gnu::always_inline]] inline f8 abs8(f8 x) { return f8(m8(x) & 0x7fffffff); }
[[gnu::always_inline]] inline int lanes_set_d4(md4 mask) {
#if defined(__AVX2__)
  return _mm256_movemask_pd(__m256d(mask));
#else
  return _mm_movemask_pd(__m128d(__builtin_shufflevector(mask, mask, 0, 1))) |
         _mm_movemask_pd(__m128d(__builtin_shufflevector(mask, mask, 2, 3))) << 2;
#endif
}
// The lanes of a mask as bits, lane 0 the lowest.
[[gnu::always_inline]] inline int lanes_set8(m8 mask) {
#if defined(__AVX2__)
  return _mm256_movemask_ps(__m256(mask));
#else
  const __m128 lo = __m128(__builtin_shufflevector(mask, mask, 0, 1, 2, 3));
  const __m128 hi = __m128(__builtin_shufflevector(mask, mask, 4, 5, 6, 7));
  return _mm_movemask_ps(lo) | _mm_movemask_ps(hi) << 4;
#endif
}

// The importance's last step: near inside the child's bounding sphere, else the intensity times
// the falloff, the receiver's cosine and the lobe over the squared distance; clamped to
// [0, FLT_MAX] (overflow and 0/0, a child of no extent at x, weigh as much as anything can);
// -1 where impossible.
[[gnu::always_inline]] inline f8 finish_importance(const WideNode& node, const ImportanceParts& q, const f8& lobe) {
  f8 value = q.inside ? q.near : node.intensity * q.falloff * q.receive * lobe * (q.inv_distance * q.inv_distance);
  const f8 largest = splat8(__FLT_MAX__);
  value = value < largest ? value : largest;  // NaN: largest
  value = max8(value, splat8(0.0f));
  return q.impossible ? splat8(-1.0f) : value;
}

// The importances at x of the node's children, lane by lane: >= 0, or -1 where the child's
// bounds prove that none of its luminaires can contribute; lanes past node.width are garbage.
// Into `value`, or with `parts` (some lane's cos^m emission, or a lobe) into *parts for the
// caller to finish (ImportanceKernel::finish). Written straight to where the next level reads
// them: a copy in the caller's SSE code would store the vector in halves, and the kernel's
// 8-lane load of it would wait for both stores to retire (no store-to-load forwarding).
inline void importance_kernel(const WideNode& node, const ImportancePoint& x, f8& value, ImportanceParts* parts) {
  struct {
    f8 px, py, pz, nx, ny, nz, abs_nx, abs_ny, abs_nz;
  } sh;
  sh.px = splat8(x.px), sh.py = splat8(x.py), sh.pz = splat8(x.pz);
  sh.nx = splat8(x.nx), sh.ny = splat8(x.ny), sh.nz = splat8(x.nz);
  sh.abs_nx = abs8(sh.nx), sh.abs_ny = abs8(sh.ny), sh.abs_nz = abs8(sh.nz);
  // Built here and copied out whole only when the caller finishes: the common case stores the
  // value alone.
  ImportanceParts q;
  const f8 dx = node.cx - sh.px, dy = node.cy - sh.py, dz = node.cz - sh.pz;
  const f8 d2 = dx * dx + dy * dy + dz * dz, r2 = node.radius * node.radius;
  // Receiver: the highest point of the box over the tangent plane (exact for a box). The margin
  // keeps rounding from ever refusing what can_contribute() would accept.
  const f8 highest = dx * sh.nx + dy * sh.ny + dz * sh.nz + node.hx * sh.abs_nx + node.hy * sh.abs_ny +
                     node.hz * sh.abs_nz;
  m8 impossible = highest < -1e-5f * (abs8(dx) + abs8(dy) + abs8(dz) + node.radius);
  // x inside the child's bounding sphere: no angle bounds (the lobe's peak, over r^2).
  q.inside = d2 <= r2;
  q.near = lanes_set8(q.inside) ? node.intensity * x.peak / max8(d2, r2) : splat8(0.0f);
  // Angles as (cos, sin) pairs, each side taken from d (d2 = |d|^2) and scaled by 1 / |d| at
  // the end: the square roots then wait only for d2 and one dot product each, not for
  // 1 / |d| (a square root and a division before them). theta_b bounds the child seen from x.
  const f8 inv_distance = 1.0f / sqrt8(d2);  // inf in an inside lane at the centre: unused
  const f8 zero = splat8(0.0f);
  const f8 sin_b = node.radius * inv_distance, cos_b = sqrt8(max8(d2 - r2, zero)) * inv_distance;
  // Emitter: the smallest angle between a normal of the cone and a direction from the child to
  // x, theta' = max(0, theta_w - theta_o - theta_b).
  f8 ad = -(node.ax * dx + node.ay * dy + node.az * dz);
  ad = node.two_sided ? abs8(ad) : ad;
  const f8 cos_w = ad * inv_distance, sin_w = sqrt8(max8(d2 - ad * ad, zero)) * inv_distance;
  const f8 cos_x = cos_w * node.cos_spread + sin_w * node.sin_spread;
  const f8 sin_x = sin_w * node.cos_spread - cos_w * node.sin_spread;
  const m8 bent = (cos_w < node.cos_spread) & (cos_x < cos_b);
  const f8 cos_e = bent ? cos_x * cos_b + sin_x * sin_b : splat8(1.0f);
  impossible |= ~q.inside & bent & (cos_e < -1e-4f);  // every normal faces away from x
  q.falloff = max8(cos_e, zero);
  // Receiver cosine at the most favourable direction of the child.
  const f8 nd = sh.nx * dx + sh.ny * dy + sh.nz * dz;
  const f8 cos_i = nd * inv_distance, sin_i = sqrt8(max8(d2 - nd * nd, zero)) * inv_distance;
  q.receive = cos_i < cos_b ? max8(cos_i * cos_b + sin_i * sin_b, zero) : splat8(1.0f);
  q.inv_distance = inv_distance;
  q.impossible = impossible;
  if (!parts) {
    value = finish_importance(node, q, splat8(x.diffuse));
    return;
  }
  q.dx = dx, q.dy = dy, q.dz = dz, q.cos_b = cos_b, q.sin_b = sin_b;
  *parts = q;
}

inline void finish_kernel(const WideNode& node, const ImportanceParts& q, const f8& lobe, f8& value) {
  value = finish_importance(node, q, lobe);
}

// The choice's vectors of N = 4 or 8 lanes: the two top levels' nodes have four children, and
// their choice in four lanes (no shuffle across 128-bit halves) gives the eight-lane one's floats
// (the lanes past a node's width weigh +0, which adds nothing).
using q4 = float __attribute__((vector_size(16)));
using qm4 = std::int32_t __attribute__((vector_size(16)));
template <int N> struct ChoiceLanes;
template <> struct ChoiceLanes<8> {
  using F = f8;
  using M = m8;
  static constexpr M kIndex{0, 1, 2, 3, 4, 5, 6, 7};
  static int bits(M mask) { return lanes_set8(mask); }
};
template <> struct ChoiceLanes<4> {
  using F = q4;
  using M = qm4;
  static constexpr M kIndex{0, 1, 2, 3};
  static int bits(M mask) { return _mm_movemask_ps(__m128(mask)); }
};

// The weights of the first `width` lanes of the given importances (-1: impossible): a floor of
// kDescentFloorF / m of the total for each of the m possible lanes, the rest by importance; even
// shares where every importance is 0 (or all are below float's normal range), and among all
// `width` lanes where none is possible (the mass that reached here needs a place to go).
template <int N>
[[gnu::always_inline]] inline void weights_n(const typename ChoiceLanes<N>::F& importances, int width,
                                             typename ChoiceLanes<N>::F& w, float& total) {
  using L = ChoiceLanes<N>;
  using F = typename L::F;
  static constexpr float kEven[kTreeWidth + 1] = {0.0f,     1.0f,     1.0f / 2, 1.0f / 3, 1.0f / 4,
                                                  1.0f / 5, 1.0f / 6, 1.0f / 7, 1.0f / 8};  // 1/m
  static constexpr int kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};  // no popcnt in x86-64
  const typename L::M used = L::kIndex < width;
  const typename L::M possible = used & (importances >= 0.0f);
  const int set = L::bits(possible), count = kBits[set & 15] + kBits[set >> 4];
  const F zero{}, one = zero + 1.0f;
  if (count == 0) {
    w = used ? one : zero, total = float(width);
    return;
  }
  // Scaled by 1/16, so that eight lanes of up to FLT_MAX (bounded importances) sum finitely.
  const F v = possible ? importances * 0.0625f : zero;
  q4 pairs;
  if constexpr (N == 8)
    pairs = __builtin_shufflevector(v, v, 0, 1, 2, 3) + __builtin_shufflevector(v, v, 4, 5, 6, 7);
  else
    pairs = v;
  total = (pairs[0] + pairs[1]) + (pairs[2] + pairs[3]);
  if (!(total >= __FLT_MIN__)) {
    w = possible ? one : zero, total = float(count);
    return;
  }
  const float floor = kDescentFloorF * kEven[count] * total;
  w = possible ? floor + kDescentKeep * v : zero;
}

// The lane whose part of [lo, lo + range) holds lo + a: lane k takes range / total x
// [cdf[k - 1], cdf[k]) (cdf: the running sum of the weights), the first lane with a share whose
// end is past a (a total < range cdf[k], compared in double), else (rounding of the sum) the last
// lane with a share. Without branches: the choice is a coin toss that no predictor learns.
template <int N>
[[gnu::always_inline]] inline void choose_n(const typename ChoiceLanes<N>::F& importances, int width, double a,
                                            double range, LaneChoice& out) {
  using F = typename ChoiceLanes<N>::F;
  F w;
  float total;
  weights_n<N>(importances, width, w, total);
  // The running sum within each half of four lanes (shifts inside 128-bit lanes: one cycle
  // each), then the first half's total added to the second (the one shuffle across them).
  F cdf = w;
  const F zero{};
  int past;
  const double at = a * double(total);
  if constexpr (N == 8) {
    cdf += __builtin_shufflevector(zero, cdf, 0, 8, 9, 10, 4, 12, 13, 14);
    cdf += __builtin_shufflevector(zero, cdf, 0, 1, 8, 9, 4, 5, 12, 13);
    cdf += __builtin_shufflevector(zero, cdf, 0, 1, 2, 3, 11, 11, 11, 11);
    const d4 lo = __builtin_convertvector(__builtin_shufflevector(cdf, cdf, 0, 1, 2, 3), d4);
    const d4 hi = __builtin_convertvector(__builtin_shufflevector(cdf, cdf, 4, 5, 6, 7), d4);
    past = lanes_set_d4(at < range * lo) | lanes_set_d4(at < range * hi) << 4;
  } else {
    cdf += __builtin_shufflevector(zero, cdf, 0, 4, 5, 6);
    cdf += __builtin_shufflevector(zero, cdf, 0, 1, 4, 5);
    past = lanes_set_d4(at < range * __builtin_convertvector(cdf, d4));
  }
  const int shared = ChoiceLanes<N>::bits(w > 0.0f);
  past &= shared;
  const int j = past ? __builtin_ctz(unsigned(past)) : 31 - __builtin_clz(unsigned(shared));
  out = {j, w[j], j > 0 ? cdf[j - 1] : 0.0f, total};
}

// A node of up to four lanes: its importances' first half.
[[gnu::always_inline]] inline q4 first_half(const f8& v) { return __builtin_shufflevector(v, v, 0, 1, 2, 3); }

inline void weights_kernel(const f8& importances, int width, LaneWeights& out) {
  if (width <= 4) {
    q4 w;
    weights_n<4>(first_half(importances), width, w, out.total);
    out.w = __builtin_shufflevector(w, q4{}, 0, 1, 2, 3, 4, 5, 6, 7);
    return;
  }
  weights_n<8>(importances, width, out.w, out.total);
}

inline void choose_kernel(const f8& importances, int width, double a, double range, LaneChoice& out) {
  if (width <= 4)
    choose_n<4>(first_half(importances), width, a, range, out);
  else
    choose_n<8>(importances, width, a, range, out);
}

}  // namespace

// The kernel's entries: the importances (finished, or left in parts), the finish from the parts
// and a lobe bound per lane, the lanes' weights, and the choice of a lane.
struct ImportanceKernel {
  void (*importance)(const WideNode& node, const ImportancePoint& x, f8& value, ImportanceParts* parts);
  void (*finish)(const WideNode& node, const ImportanceParts& parts, const f8& lobe, f8& value);
  void (*weights)(const f8& importances, int width, LaneWeights& out);
  void (*choose)(const f8& importances, int width, double a, double range, LaneChoice& out);
};
// For any x86-64 CPU (tree_importance_sse.cpp) and for one with AVX2 (tree_importance_avx2.cpp).
extern const ImportanceKernel tree_importance_sse, tree_importance_avx2;

}  // namespace dl::detail
