#pragma once
// The library's reflection model: Lambertian plus normalized Phong (scene_description.h's Material).

#include <directlight/export.h>
#include <directlight/scene_description.h>

#include <glm/glm.hpp>

namespace dl {

// Reflected radiance (W sr^-1 m^-2) of Lambertian plus normalized Phong reflection, for unit
// directions wi (towards the light) and wo (towards the viewer) on the normal's side.
DL_API glm::vec3 eval_brdf(const Material& m, const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo);

}  // namespace dl
