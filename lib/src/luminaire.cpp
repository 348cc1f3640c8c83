#include <directlight/error.h>
#include <directlight/luminaire.h>

#include "sampling_math.h"
#include "strategy_names.h"
#include "sphere_sampling.h"
#include "triangle_sampling.h"

#include <cmath>
#include <limits>

namespace dl {

using detail::kPi;

namespace {

constexpr std::pair<TriangleSampling, std::string_view> kTriangleNames[] = {
    {TriangleSampling::Area, "area"},
    {TriangleSampling::UnitTriangle, "unit-triangle"},
    {TriangleSampling::Spherical, "spherical"},
    {TriangleSampling::Auto, "auto"}};
constexpr std::pair<SphereSampling, std::string_view> kSphereNames[] = {
    {SphereSampling::Area, "area"},
    {SphereSampling::Visible, "visible"},
    {SphereSampling::SolidAngle, "solid-angle"}};

}  // namespace

TriangleSampling parse_triangle_sampling(std::string_view name) {
  return detail::parse_name(kTriangleNames, name, "triangle sampling");
}
SphereSampling parse_sphere_sampling(std::string_view name) {
  return detail::parse_name(kSphereNames, name, "sphere sampling");
}
std::string_view to_string(TriangleSampling s) { return detail::name_of(kTriangleNames, s); }
std::string_view to_string(SphereSampling s) { return detail::name_of(kSphereNames, s); }

glm::vec3 emitted_radiance(const Emission& e, float cos_theta) {
  if (e.two_sided) cos_theta = std::abs(cos_theta);
  if (cos_theta <= 0.0f) return glm::vec3(0.0f);
  return e.exponent == 0.0f ? e.radiance : e.radiance * std::pow(cos_theta, e.exponent);
}

namespace {

// Power of a surface of `area` emitting Le cos^m(theta') from `sides` sides:
// Le * area * integral of cos^m cos over the hemisphere = Le * area * 2 pi / (m + 2).
glm::vec3 surface_power(const Emission& e, float area, int sides) {
  return e.radiance * (area * 2.0f * kPi / (e.exponent + 2.0f) * static_cast<float>(sides));
}

struct Sampler {
  const SamplingOptions& options;
  const glm::vec3& x;
  glm::vec2 u;
  const glm::vec4* reach;  // a triangle's auto_reach, to resolve `auto` by; nullptr: no triangle

  LightSample operator()(const TriangleLuminaire& t) const {
    const TriangleSampling s = options.triangles;
    return detail::sample_triangle(t, reach ? detail::resolve_auto(*reach, s, x) : s, x, u);
  }
  LightSample operator()(const SphereLuminaire& s) const {
    return detail::sample_sphere(s, options.spheres, x, u);
  }
  LightSample operator()(const SunLuminaire& sun) const {
    LightSample s;
    s.distance = std::numeric_limits<float>::infinity();
    if (sun.one_minus_cos <= 0.0f) {
      s.wi = sun.direction;
      s.Le = sun.irradiance;
      s.pdf = 1.0f;
      s.is_delta = true;
    } else {
      s.wi = detail::sample_cone(sun.direction, sun.one_minus_cos, u);
      s.Le = sun.radiance;
      s.pdf = 1.0f / (2.0f * kPi * sun.one_minus_cos);
    }
    s.normal = -s.wi;
    return s;
  }
};

}  // namespace

LightSet::LightSet(std::vector<LuminaireShape> luminaires, SamplingOptions options,
                   float sun_cross_section)
    : luminaires_(std::make_shared<const std::vector<LuminaireShape>>(std::move(luminaires))),
      options_(options),
      sun_cross_section_(sun_cross_section) {
  std::vector<glm::vec4> reach(luminaires_->size(), glm::vec4(0.0f));
  for (std::size_t i = 0; i < reach.size(); ++i)
    if (const auto* t = std::get_if<TriangleLuminaire>(&(*luminaires_)[i])) reach[i] = detail::auto_reach(*t);
  reach_ = std::make_shared<const std::vector<glm::vec4>>(std::move(reach));
}

LightSet LightSet::with_densities(SamplingOptions densities) const {
  LightSet out = *this;
  out.options_ = densities;
  return out;
}

LightSample LightSet::sample(std::size_t i, const glm::vec3& x, const glm::vec3& /*n*/,
                             glm::vec2 u) const {
  return std::visit(Sampler{options_, x, u, &(*reach_)[i]}, (*luminaires_)[i]);
}

TriangleSampling LightSet::triangle_density(std::size_t i, const glm::vec3& x) const {
  return detail::resolve_auto((*reach_)[i], options_.triangles, x);
}

LightSample LightSet::sample_for_estimate(std::size_t i, const glm::vec3& x, glm::vec2 u) const {
  const SamplingOptions cheap{TriangleSampling::Area, SphereSampling::Visible};
  return std::visit(Sampler{cheap, x, u, nullptr}, (*luminaires_)[i]);  // area: nothing to resolve
}

float LightSet::pdf(std::size_t i, const glm::vec3& x, const glm::vec3& /*n*/,
                    const glm::vec3& wi) const {
  const LuminaireShape& l = (*luminaires_)[i];
  if (const auto* t = std::get_if<TriangleLuminaire>(&l))
    return detail::pdf_triangle(*t, detail::resolve_auto((*reach_)[i], options_.triangles, x), x, wi);
  if (const auto* s = std::get_if<SphereLuminaire>(&l))
    return detail::pdf_sphere(*s, options_.spheres, x, wi);
  const auto& sun = std::get<SunLuminaire>(l);
  if (sun.one_minus_cos <= 0.0f) return 0.0f;  // a delta direction has no density
  // 1 - cos of the angle to the sun as |wi - direction|^2 / 2: cos_half_angle in float puts the
  // edge of the sun's disc 0.3% of its radius off, and sampled directions outside it.
  const glm::vec3 d = wi - sun.direction;
  return 0.5f * glm::dot(d, d) <= sun.one_minus_cos ? 1.0f / (2.0f * kPi * sun.one_minus_cos)
                                                    : 0.0f;
}

glm::vec3 LightSet::power(std::size_t i) const {
  const LuminaireShape& l = (*luminaires_)[i];
  if (const auto* t = std::get_if<TriangleLuminaire>(&l))
    return surface_power(t->emission, t->area, t->emission.two_sided ? 2 : 1);
  if (const auto* s = std::get_if<SphereLuminaire>(&l))
    return surface_power(s->emission, 4.0f * kPi * s->radius * s->radius, 1);
  return std::get<SunLuminaire>(l).irradiance * sun_cross_section_;
}

bool LightSet::can_contribute(std::size_t i, const glm::vec3& x, const glm::vec3& n) const {
  const LuminaireShape& l = (*luminaires_)[i];
  if (const auto* t = std::get_if<TriangleLuminaire>(&l)) return detail::can_contribute(*t, x, n);
  if (const auto* s = std::get_if<SphereLuminaire>(&l)) {
    // The part facing x is seen in the cone towards the sphere; it reaches above the plane iff
    // the sphere itself does.
    const glm::vec3 d = s->center - x;
    return glm::dot(d, d) > s->radius * s->radius && glm::dot(d, n) + s->radius > 0;
  }
  const auto& sun = std::get<SunLuminaire>(l);
  const float sin_half = std::sqrt(sun.one_minus_cos * (2.0f - sun.one_minus_cos));
  return glm::dot(n, sun.direction) > -sin_half;
}

}  // namespace dl
