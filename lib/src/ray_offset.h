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
// ch. 6). n points to the side the ray leaves from.
inline glm::vec3 offset_point(const glm::vec3& p, const glm::vec3& n) {
  constexpr float kOrigin = 1.0f / 32.0f;
  constexpr float kFloatScale = 1.0f / 65536.0f;
  constexpr float kIntScale = 256.0f;
  // The three coordinates in the lanes of one SIMD register (two of these run for every shadow
  // ray; one lane at a time they were 48 instructions). The same operations as per coordinate:
  // the same bits.
  const f4 x{p.x, p.y, p.z, 0.0f}, d{n.x, n.y, n.z, 0.0f};
  const m4 of = __builtin_convertvector(kIntScale * d, m4);  // truncated, as static_cast does
  const m4 negative = x < 0.0f;                             // -1 where p < 0: then -of
  const f4 stepped = f4(m4(x) + ((of ^ negative) - negative));
  const f4 magnitude = f4(m4(x) & 0x7fffffff);
  const f4 out = magnitude < kOrigin ? x + kFloatScale * d : stepped;
  return {out[0], out[1], out[2]};
}

// Scene::spawn and Scene::spawn_to (scene.h).
inline Ray spawn(const glm::vec3& p, const glm::vec3& n, const glm::vec3& dir) {
  const glm::vec3 side = glm::dot(n, dir) >= 0 ? n : -n;
  return Ray{offset_point(p, side), dir, std::numeric_limits<float>::infinity()};
}
inline Ray spawn_to(const glm::vec3& p, const glm::vec3& n, const glm::vec3& target,
                    const glm::vec3& target_normal) {
  const glm::vec3 d = target - p;
  const glm::vec3 o = offset_point(p, glm::dot(n, d) >= 0 ? n : -n);
  const glm::vec3 t = offset_point(target, glm::dot(target_normal, d) <= 0 ? target_normal
                                                                          : -target_normal);
  // Stop a hair before the offset target: t's rounding grows with the ray's length.
  return Ray{o, t - o, 1.0f - 1e-5f};
}

}  // namespace dl::detail
