#pragma once
// The ray-traceable scene: every triangle mesh and sphere of a SceneDescription (at one frame) in
// world space, in one Embree BVH, with the luminaires collected into a LightSet.

#include <directlight/bsdf.h>
#include <directlight/export.h>
#include <directlight/luminaire.h>
#include <directlight/scene_description.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <vector>

namespace dl {

struct DL_API Ray {
  glm::vec3 origin{0.0f};
  glm::vec3 direction{0.0f, 0.0f, 1.0f};  // need not be unit; t is measured in its length
  float tmax = std::numeric_limits<float>::infinity();
};

struct DL_API SurfaceHit {
  float t = 0.0f;                     // ray parameter of the hit
  glm::vec3 point{0.0f};              // on the surface (re-projected onto spheres)
  glm::vec3 normal{0.0f};             // unit geometric normal: a triangle's front, a sphere's outside
  std::uint32_t geometry = 0;         // Embree geometry id: one per mesh or sphere
  std::uint32_t primitive = 0;        // triangle index within the mesh (0 for spheres)
  const Material* material = nullptr; // never null
  const PhongBsdf* bsdf = nullptr;    // never null: the material's reflection, owned by the Scene
  const Emission* emission = nullptr; // never null; radiance 0 for non-emitters
  std::int32_t luminaire = -1;        // the luminaire hit (an index into lights()), -1 if none
};

// Threads: once built, a Scene is immutable and every const method (intersect, occluded, emitted)
// may be called from any number of threads at once. It owns its materials: the pointers of a
// SurfaceHit live as long as the Scene.
class DL_API Scene {
 public:
  // The description as it stands: a scene with JSON animation tracks is built from the values
  // its shapes, camera and sun are written with, which is no particular frame (the tracks are
  // not applied); build at_frame(description, frame) (animation.h) for a frame. glTF node
  // animations are refused with that advice. Throws dl::Error for what cannot be traced. The
  // lights() have the default densities; the estimators use their own (EstimatorOptions).
  explicit Scene(const SceneDescription& description);
  ~Scene();
  Scene(Scene&&) noexcept;
  Scene& operator=(Scene&&) noexcept;

  std::optional<SurfaceHit> intersect(const Ray& ray) const;
  bool occluded(const Ray& ray) const;
  // Many rays at once, through Embree's stream API: hits[i] (blocked[i]) answers rays[i], and
  // the spans have one size. `coherent` says that the rays start and point alike (a pixel's
  // camera rays), which lets Embree trace them as packets.
  void intersect(std::span<const Ray> rays, std::span<std::optional<SurfaceHit>> hits,
                 bool coherent = false) const;
  void occluded(std::span<const Ray> rays, std::span<bool> blocked, bool coherent = false) const;

  // A ray leaving the surface point p (unit geometric normal n) in direction dir that cannot hit
  // its own surface, and, when `target` is given, stops just short of that point (whose surface
  // normal is `target_normal`), so it cannot hit the luminaire it aims at either.
  static Ray spawn(const glm::vec3& p, const glm::vec3& n, const glm::vec3& dir);
  static Ray spawn_to(const glm::vec3& p, const glm::vec3& n, const glm::vec3& target,
                      const glm::vec3& target_normal);

  // The radiance a hit surface emits back along -ray_direction (W sr^-1 m^-2).
  glm::vec3 emitted(const SurfaceHit& hit, const glm::vec3& ray_direction) const;

  const Camera& camera() const { return camera_; }
  const LightSet& lights() const { return lights_; }
  std::size_t triangle_count() const { return triangle_count_; }
  // Radius of a sphere around the scene's bounding box (0 for an empty scene).
  float bounding_radius() const { return bounding_radius_; }
  std::size_t sphere_count() const { return sphere_count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Camera camera_;
  LightSet lights_;
  std::size_t triangle_count_ = 0;
  std::size_t sphere_count_ = 0;
  float bounding_radius_ = 0.0f;
};

}  // namespace dl
