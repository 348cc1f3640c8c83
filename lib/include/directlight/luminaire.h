#pragma once
// Luminaires and their sampling. A luminaire is one emissive triangle, one emissive sphere, or the
// sun. For a shading point x with unit normal n and a caller-supplied u in [0,1)^2, a luminaire
// returns a point on itself with the pdf of that choice per unit solid angle at x (Eq. 3's density
// p, converted from area measure by d^2 / |cos theta'|).

#include <directlight/export.h>
#include <directlight/scene_description.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace dl {

struct DL_API LightSample {
  glm::vec3 point{0.0f};    // on the luminaire (for the sun: unused)
  glm::vec3 normal{0.0f};   // the luminaire's unit normal at `point`, on its emitting side
  glm::vec3 wi{0.0f};       // unit direction from x towards `point` (or the sun)
  float distance = 0.0f;    // from x to `point`; infinity for the sun
  glm::vec3 Le{0.0f};       // radiance emitted towards x (W sr^-1 m^-2); delta sun: irradiance
  float pdf = 0.0f;         // per unit solid angle at x; 0 marks a sample that carries nothing;
                            // for a delta luminaire the discrete probability 1
  bool is_delta = false;    // the sun with angular diameter 0
};

// Densities on one luminaire, chosen by name (dlrender's --triangle-sampling, --sphere-sampling).
//   triangles: "area" (p = 1/A), "unit-triangle" (the paper's imaginary triangle), "spherical"
//              (uniform in solid angle, Arvo 1995); the last two fall back to "area" where the
//              triangle subtends less than 1e-8 sr or more than 6.22 sr (x almost on it).
//              "auto": "spherical" where x is within 3 of the triangle's longest edges of its
//              centroid, "area" farther off, where the exact density's gain is lost in the image's
//              other noise but its cost (twice an area sample's) is not.
//   spheres:   "area" (uniform over the sphere), "visible" (uniform over the cap seen from x),
//              "solid-angle" (uniform in the cone towards it); x on or inside: "area".
enum class TriangleSampling { Area, UnitTriangle, Spherical, Auto };
enum class SphereSampling { Area, Visible, SolidAngle };

DL_API TriangleSampling parse_triangle_sampling(std::string_view name);  // throws dl::Error listing names
DL_API SphereSampling parse_sphere_sampling(std::string_view name);
DL_API std::string_view to_string(TriangleSampling s);
DL_API std::string_view to_string(SphereSampling s);

// The defaults are dlrender's, so that a Scene built with them renders what dlrender does.
struct DL_API SamplingOptions {
  TriangleSampling triangles = TriangleSampling::Auto;
  SphereSampling spheres = SphereSampling::SolidAngle;
};

// World-space luminaire shapes.
struct DL_API TriangleLuminaire {
  glm::vec3 p0, e1, e2;     // vertices p0, p0 + e1, p0 + e2
  glm::vec3 normal;         // unit, the front side: normalize(e1 x e2)
  float area;               // m^2, > 0
  Emission emission;
};

struct DL_API SphereLuminaire {
  glm::vec3 center;
  float radius;             // > 0
  Emission emission;
};

struct DL_API SunLuminaire {
  glm::vec3 direction;      // unit, towards the sun
  glm::vec3 irradiance;     // W m^-2 on a surface facing the sun
  float cos_half_angle;     // cosine of half the angular diameter; 1 for a delta direction
  float one_minus_cos;      // 1 - cos_half_angle, computed without cancellation (2 sin^2(half/2))
  glm::vec3 radiance;       // irradiance / (pi sin^2 half angle): uniform over the cone
};

using LuminaireShape = std::variant<TriangleLuminaire, SphereLuminaire, SunLuminaire>;

class DL_API LightSet {
 public:
  LightSet() = default;
  // `sun_cross_section` (m^2): the area over which the sun's irradiance counts as power, the
  // scene's bounding disc (Scene passes pi r^2 of its bounding sphere); 1 gives W m^-2.
  LightSet(std::vector<LuminaireShape> luminaires, SamplingOptions options,
           float sun_cross_section = 1.0f);

  std::size_t size() const { return luminaires_->size(); }
  bool empty() const { return luminaires_->empty(); }
  const LuminaireShape& operator[](std::size_t i) const { return (*luminaires_)[i]; }
  // The densities sample() and pdf() use.
  const SamplingOptions& options() const { return options_; }
  // The same luminaires (shared, not copied: O(1)) with other densities. The densities are the
  // light sampling's choice (EstimatorOptions::densities), not the scene's: changing them builds
  // nothing again.
  LightSet with_densities(SamplingOptions densities) const;

  // A point on luminaire i seen from (x, n); u in [0,1)^2.
  LightSample sample(std::size_t i, const glm::vec3& x, const glm::vec3& n, glm::vec2 u) const;
  // The density sample(i, x, ...) takes on triangle i from x: options().triangles, with `auto`
  // resolved (before the fallback to area where the solid angle is out of range).
  TriangleSampling triangle_density(std::size_t i, const glm::vec3& x) const;
  // A point of luminaire i for a quick estimate of its contribution (the paper's "random point"
  // of the alpha estimate): uniform in area over what can face x (a triangle; a sphere's visible
  // cap), whatever the chosen densities, because it is cheap. Its pdf is that density's.
  LightSample sample_for_estimate(std::size_t i, const glm::vec3& x, glm::vec2 u) const;
  // The solid-angle pdf at x with which sample() returns the luminaire point first hit along wi
  // (0 if wi misses luminaire i).
  float pdf(std::size_t i, const glm::vec3& x, const glm::vec3& n, const glm::vec3& wi) const;
  // Total emitted power, W per channel; the sun's: its irradiance over the sun cross-section.
  // What `power` and the features weigh luminaires by.
  glm::vec3 power(std::size_t i) const;
  float sun_cross_section() const { return sun_cross_section_; }
  // False only if no point of luminaire i is strictly above the tangent plane at x or, for a
  // one-sided luminaire, none of its points faces x.
  bool can_contribute(std::size_t i, const glm::vec3& x, const glm::vec3& n) const;
  // A hint, no effect on any result: starts bringing what sample(i, ...) reads into the cache.
  // A light sampler calls it when it has chosen i, so that the miss on a large set's
  // luminaires overlaps other work (the light tree at 65,536 luminaires).
  void prefetch(std::size_t i) const {
    __builtin_prefetch(&(*luminaires_)[i]);
    __builtin_prefetch(&(*reach_)[i]);
  }

 private:
  std::shared_ptr<const std::vector<LuminaireShape>> luminaires_ =
      std::make_shared<const std::vector<LuminaireShape>>();
  // Per luminaire, a triangle's reach of `auto` (triangle_sampling.h's auto_reach), computed once.
  std::shared_ptr<const std::vector<glm::vec4>> reach_ = std::make_shared<const std::vector<glm::vec4>>();
  SamplingOptions options_;
  float sun_cross_section_ = 1.0f;
};

// Radiance emitted by `e` in a direction making cosine `cos_theta` with the emitting normal
// (negative: behind it). Eq. 1's Le with the directional factor cos^m.
DL_API glm::vec3 emitted_radiance(const Emission& e, float cos_theta);

}  // namespace dl
