#include <directlight/brdf.h>

#include "sampling_math.h"

#include <cmath>

namespace dl {

glm::vec3 eval_brdf(const Material& m, const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) {
  glm::vec3 f = m.albedo * (1.0f / detail::kPi);
  if (m.specular != glm::vec3(0.0f)) {
    // Normalized Phong: (n + 2) / (2 pi) cos^n of the angle between wi and wo's mirror direction.
    const glm::vec3 r = 2.0f * glm::dot(wo, n) * n - wo;
    const float c = glm::dot(r, wi);
    if (c > 0.0f)
      f += m.specular * ((m.exponent + 2.0f) / (2.0f * detail::kPi) * std::pow(c, m.exponent));
  }
  return f;
}

}  // namespace dl
