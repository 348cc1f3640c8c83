#pragma once
// Reflection at a shading point, as the estimators ask for it. A renderer with BSDFs of its own
// implements Bsdf; PhongBsdf, the library's Lambertian plus normalized Phong (scene_description.h's
// Material), is one implementation. Directions are unit world-space vectors: wo towards the viewer,
// wi towards where the light comes from, both judged against the unit normal n on the viewer's
// side (dot(n, wo) >= 0).
//
// Thread safety: the estimators call only the const methods, from many threads at once; a Bsdf
// must allow that (PhongBsdf does). They keep no pointer to it beyond the call it is passed to.

#include <directlight/export.h>
#include <directlight/scene_description.h>

#include <glm/glm.hpp>

#include <optional>

namespace dl {

struct DL_API BsdfSample {
  glm::vec3 wi{0.0f};  // unit
  glm::vec3 f{0.0f};   // f(wi, wo), sr^-1
  float pdf = 0.0f;    // per unit solid angle; 0: no direction (the sample carries nothing)
};

// A bound of a reflection the light samplers weigh luminaires with (the tree's node bounds):
// luminance(f(wi, wo)) <= diffuse + specular * max(0, dot(wi, mirror(wo)))^exponent, mirror(wo) the
// reflection of wo about n.
struct DL_API ReflectionBound {
  float diffuse = 0.0f;
  float specular = 0.0f;
  float exponent = 0.0f;
};

class DL_API Bsdf {
 public:
  virtual ~Bsdf() = default;

  // f(wi, wo) in sr^-1 (the cosine of wi is the estimator's).
  virtual glm::vec3 eval(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const = 0;

  // For MIS: a direction drawn for u in [0, 1)^2, its f and its pdf. The default draws the
  // cosine-weighted hemisphere about n, which is unbiased with any f; override it, and pdf() with
  // it, to draw where f is large.
  virtual BsdfSample sample(const glm::vec3& n, const glm::vec3& wo, glm::vec2 u) const;
  // The solid-angle pdf with which sample() returns wi; it must agree with sample()'s.
  virtual float pdf(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const;

  // What the light samplers may assume of f (nothing: they weigh it as Lambertian, which is
  // unbiased but samples a glossy lobe's luminaires less well).
  virtual std::optional<ReflectionBound> bound() const { return std::nullopt; }

  // f when it is the same for every wi and wo (a Lambertian surface); nullopt if it may vary.
  // The estimators then evaluate it once per shading point instead of once per shadow ray; it
  // must equal eval()'s value to the bit.
  virtual std::optional<glm::vec3> constant() const { return std::nullopt; }
};

// Lambertian plus normalized Phong: f = albedo / pi + specular (m + 2) / (2 pi) cos^m(alpha), alpha
// the angle between wi and wo's mirror direction. sample() picks the diffuse or the Phong lobe in
// proportion to the luminance of albedo and specular, then the cosine or the cos^m lobe.
class DL_API PhongBsdf final : public Bsdf {
 public:
  explicit PhongBsdf(const Material& m);  // keeps a pointer: `m` must outlive it

  glm::vec3 eval(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const override;
  BsdfSample sample(const glm::vec3& n, const glm::vec3& wo, glm::vec2 u) const override;
  float pdf(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const override;
  std::optional<ReflectionBound> bound() const override;
  std::optional<glm::vec3> constant() const override { return constant_; }

 private:
  const Material* m_;
  float specular_share_;  // the probability of sampling the Phong lobe
  // Computed once, and kept as the optional it is returned as: assembled at each call, its pieces
  // went through the stack and were read back whole (a store-forwarding stall per sample).
  std::optional<ReflectionBound> bound_;
  std::optional<glm::vec3> constant_;  // albedo / pi without a Phong lobe
};

}  // namespace dl
