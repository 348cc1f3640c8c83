#pragma once
// Four lanes of floats for the code that evaluates four things at once (internal): the light
// tree's children, the samples of one luminaire from four shading points. GCC/Clang vector
// extensions: arithmetic and comparisons are lane-wise (a float operand is every lane's), a
// comparison gives a mask of -1/0 lanes, and `mask ? a : b` picks lane by lane. Each lane
// rounds as the scalar operation does (SSE2 is IEEE single precision, and nothing is contracted
// into an FMA without -mfma), so a lane-wise port of scalar code gives the same floats.

#include <glm/glm.hpp>

#include <immintrin.h>

#include <cmath>
#include <cstdint>

namespace dl::detail {

using f4 = float __attribute__((vector_size(16)));
using m4 = std::int32_t __attribute__((vector_size(16)));
using v2d = double __attribute__((vector_size(16)));
inline constexpr int kWidth = 4;

inline f4 splat4(float x) { return f4{x, x, x, x}; }
inline f4 sqrt4(f4 x) {
#if defined(__SSE__)
  return _mm_sqrt_ps(x);
#else
  return f4{std::sqrt(x[0]), std::sqrt(x[1]), std::sqrt(x[2]), std::sqrt(x[3])};
#endif
}
// a > b ? a : b (b where either is NaN), as one instruction: GCC does not always see it.
inline f4 max4(f4 a, f4 b) { return _mm_max_ps(a, b); }
// |x| as x without its sign bit (x < 0 ? -x : x is five SSE2 instructions).
inline f4 abs4(f4 x) { return f4(m4(x) & 0x7fffffff); }
// std::min and std::max lane by lane, NaNs and all: (b < a ? b : a), (a < b ? b : a).
inline f4 std_min4(f4 a, f4 b) { return b < a ? b : a; }
inline f4 std_max4(f4 a, f4 b) { return a < b ? b : a; }
// The lanes of a comparison's mask as bits, lane 0 the lowest.
inline int lanes_set(m4 mask) { return _mm_movemask_ps(_mm_castsi128_ps(__m128i(mask))); }
inline int lanes_set(v2d a, v2d b) {  // two lanes of doubles each: a's are bits 0-1, b's 2-3
  const auto bits = [](v2d m) { return _mm_movemask_pd(m); };
  return bits(a) | bits(b) << 2;
}

// Three coordinates of four vectors; glm's operations in glm's order (dot: (x + y) + z).
struct V4 {
  f4 x, y, z;
};
inline V4 operator+(const V4& a, const V4& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V4 operator-(const V4& a, const V4& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V4 operator-(const V4& a) { return {-a.x, -a.y, -a.z}; }
inline V4 operator*(const V4& a, f4 s) { return {a.x * s, a.y * s, a.z * s}; }
inline V4 operator*(const V4& a, const V4& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline V4 operator*(f4 s, const V4& a) { return {s * a.x, s * a.y, s * a.z}; }
inline f4 dot(const V4& a, const V4& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V4 cross(const V4& a, const V4& b) {
  return {a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y};
}
// -1 in the lanes where v is the zero vector (as glm's v == vec3(0)).
inline m4 zero4(const V4& v) { return (v.x == 0.0f) & (v.y == 0.0f) & (v.z == 0.0f); }
// m ? a : b lane by lane.
inline V4 select(m4 m, const V4& a, const V4& b) { return {m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z}; }
// -1 in the lanes whose bit is set in `bits` (lane 0 the lowest), 0 elsewhere.
inline m4 lanes_mask(int bits) { return (m4{1, 2, 4, 8} & bits) != 0; }
inline V4 splat4(const glm::vec3& v) { return {splat4(v.x), splat4(v.y), splat4(v.z)}; }
// Lane k of each coordinate of v[0..3], and back.
inline V4 gather4(const glm::vec3 (&v)[4]) {
  return {f4{v[0].x, v[1].x, v[2].x, v[3].x}, f4{v[0].y, v[1].y, v[2].y, v[3].y},
          f4{v[0].z, v[1].z, v[2].z, v[3].z}};
}
inline glm::vec3 lane(const V4& v, int k) { return {v.x[k], v.y[k], v.z[k]}; }
inline void set_lane(V4& v, int k, const glm::vec3& x) {
  v.x[k] = x.x;
  v.y[k] = x.y;
  v.z[k] = x.z;
}

}  // namespace dl::detail
