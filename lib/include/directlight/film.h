#pragma once
// A rendered image as the renderer produces it and the image writers read it: scene-linear RGB
// radiance per pixel with the variance of each pixel's mean. Plain data, no dependency beyond GLM,
// so that writing an image needs nothing of the renderer.

#include <directlight/export.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <vector>

namespace dl {

// Scene-linear Rec.709 RGB radiance (W sr^-1 m^-2) per pixel, row-major, row 0 at the top.
struct DL_API Film {
  int width = 0;
  int height = 0;
  std::vector<glm::vec3> mean;           // mean radiance of the pixel's samples
  // The variance of that mean as if the samples were independent (sample variance / spp): with
  // the sobol sampler an upper bound, often a loose one.
  std::vector<glm::vec3> mean_variance;

  glm::vec3 at(int x, int y) const { return mean[std::size_t(y) * width + x]; }
};

}  // namespace dl
