#pragma once
// The pinhole camera of a scene description as rays: the one the renderer, the reference-data
// gathering and a renderer of one's own all use, so that their pixels agree. Conventions
// (docs/scene_format.md, as Mitsuba 3 and pbrt-v4): the image's right is
// normalize(cross(forward, up)), its up is cross(right, forward), image position (0, 0) is the
// top-left corner of the image and (width, height) its bottom-right, so row 0 is the top row;
// `fov_y` is the full vertical angle and the horizontal one follows from the aspect ratio.
//
// A value type, cheap to copy and safe to share between threads. Header-only: the per-sample
// `direction` inlines into the caller's loop.

#include <directlight/scene_description.h>

#include <glm/glm.hpp>

#include <cmath>

namespace dl {

class PinholeCamera {
 public:
  // `camera` as SceneDescription holds it: a forward direction and an up that is not parallel
  // to it, fov_y in (0, 180), a resolution of at least 1 x 1 (the loaders check all of this).
  explicit PinholeCamera(const Camera& camera)
      : origin_(camera.position),
        forward_(glm::normalize(camera.look_at - camera.position)),
        right_(glm::normalize(glm::cross(forward_, camera.up))),
        up_(glm::cross(right_, forward_)),
        tan_half_(std::tan(glm::radians(0.5f * camera.fov_y))),
        aspect_(static_cast<float>(camera.resolution.x) / static_cast<float>(camera.resolution.y)),
        width_(camera.resolution.x),
        height_(camera.resolution.y) {}

  // Where every ray starts: the pinhole.
  const glm::vec3& origin() const { return origin_; }
  // The unit direction of the ray through image position (x, y), in pixels: (0, 0) is the
  // top-left corner, (width, height) the bottom-right; pixel (i, j) covers [i, i+1) x [j, j+1).
  glm::vec3 direction(float x, float y) const {
    const float sx = (2.0f * x / static_cast<float>(width_) - 1.0f) * tan_half_ * aspect_;
    const float sy = (1.0f - 2.0f * y / static_cast<float>(height_)) * tan_half_;
    return glm::normalize(forward_ + sx * right_ + sy * up_);
  }

  int width() const { return width_; }
  int height() const { return height_; }
  // The orthonormal frame: forward (the optical axis), right and up of the image.
  const glm::vec3& forward() const { return forward_; }
  const glm::vec3& right() const { return right_; }
  const glm::vec3& up() const { return up_; }
  // What direction() scales the image plane by: tan(fov_y / 2), and width / height.
  float tan_half() const { return tan_half_; }
  float aspect() const { return aspect_; }

 private:
  glm::vec3 origin_, forward_, right_, up_;
  float tan_half_, aspect_;  // tan(fov_y / 2); width / height
  int width_, height_;
};

}  // namespace dl
