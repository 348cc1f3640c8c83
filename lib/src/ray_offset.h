#pragma once
// Rays that leave a surface (internal): what Scene::spawn and Scene::spawn_to do, inline, so that
// the estimators' shadow rays are built where they are written.

#include <directlight/scene.h>

#include "lanes.h"

#include <glm/glm.hpp>

#include <cstdint>
#include <limits>

namespace dl::detail {

// Moves p off its surface along n by an amount that grows with |p|'s float spacing: integer
// ulp steps away from the origin, a fixed step near it (Waechter & Binder, Ray Tracing Gems 2019,
// ch. 6). n points to the side the ray leaves from. The three coordinates in the lanes of one
// SIMD register (one lane at a time they were 48 instructions), the same operations as per
// coordinate: the same bits.
inline f4 offset_point(f4 x, f4 d) {
  constexpr float kOrigin = 1.0f / 32.0f;
  constexpr float kFloatScale = 1.0f / 65536.0f;
  constexpr float kIntScale = 256.0f;
  const m4 of = __builtin_convertvector(kIntScale * d, m4);  // truncated, as static_cast does
  const m4 negative = x < 0.0f;                             // -1 where p < 0: then -of
  const f4 stepped = f4(m4(x) + ((of ^ negative) - negative));
  const f4 magnitude = f4(m4(x) & 0x7fffffff);
  return magnitude < kOrigin ? x + kFloatScale * d : stepped;
}
inline f4 lanes(const glm::vec3& v) { return f4{v.x, v.y, v.z, 0.0f}; }
// Stored coordinate by coordinate: a vec3 built in pieces and then copied whole made the copy
// wait for the pieces (a store-forwarding stall per shadow ray).
inline void store(f4 v, glm::vec3& out) {
  out.x = v[0];
  out.y = v[1];
  out.z = v[2];
}

// spawn_to's rays stop a hair before the offset target: t's rounding grows with the ray's length.
inline constexpr float kSpawnToTmax = 1.0f - 1e-5f;

// Scene::spawn and Scene::spawn_to (scene.h), written into `out`.
inline void spawn(const glm::vec3& p, const glm::vec3& n, const glm::vec3& dir, Ray& out) {
  const glm::vec3 side = glm::dot(n, dir) >= 0 ? n : -n;
  store(offset_point(lanes(p), lanes(side)), out.origin);
  out.direction = dir;
  out.tmax = std::numeric_limits<float>::infinity();
}
inline void spawn_to(const glm::vec3& p, const glm::vec3& n, const glm::vec3& target,
                     const glm::vec3& target_normal, Ray& out) {
  const glm::vec3 d = target - p;
  const f4 o = offset_point(lanes(p), lanes(glm::dot(n, d) >= 0 ? n : -n));
  const f4 t = offset_point(lanes(target), lanes(glm::dot(target_normal, d) <= 0 ? target_normal : -target_normal));
  store(o, out.origin);
  store(t - o, out.direction);
  out.tmax = kSpawnToTmax;
}

// spawn_to for four points and targets in SIMD lanes, coordinate by coordinate: the same rays
// to the bit (tmax is spawn_to's).
inline void spawn_to4(const V4& p, const V4& n, const V4& target, const V4& target_normal, V4& origin,
                      V4& direction) {
  const V4 d = target - p;
  const V4 side = select(dot(n, d) >= 0.0f, n, -n);
  const V4 target_side = select(dot(target_normal, d) <= 0.0f, target_normal, -target_normal);
  origin = {offset_point(p.x, side.x), offset_point(p.y, side.y), offset_point(p.z, side.z)};
  const V4 t{offset_point(target.x, target_side.x), offset_point(target.y, target_side.y),
             offset_point(target.z, target_side.z)};
  direction = t - origin;
}

}  // namespace dl::detail
