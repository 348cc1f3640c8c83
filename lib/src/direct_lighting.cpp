#include <directlight/direct_lighting.h>
#include <directlight/error.h>

#include "sampling_math.h"
#include "triangle_sampling.h"
#include "strategy_names.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace dl {

using detail::kPi;
using detail::luminance;

namespace {

constexpr std::pair<EstimatorMode, std::string_view> kModeNames[] = {
    {EstimatorMode::PerLight, "per-light"},
    {EstimatorMode::Union, "union"},
    {EstimatorMode::SunPlusUnion, "sun+union"}};
constexpr std::pair<AlphaStrategy, std::string_view> kAlphaNames[] = {
    {AlphaStrategy::Uniform, "uniform"},
    {AlphaStrategy::Power, "power"},
    {AlphaStrategy::Estimate, "estimate"},
    {AlphaStrategy::Center, "center"},
    {AlphaStrategy::Fitted, "fitted"}};

// Eq. 3 for one sampled point with the visibility left out: f Le cos(theta) / p.
glm::vec3 unoccluded(const LightSample& s, const ShadingPoint& sp) {
  if (s.pdf <= 0.0f || s.Le == glm::vec3(0.0f)) return glm::vec3(0.0f);
  const float cos_theta = glm::dot(sp.normal, s.wi);
  if (cos_theta <= 0.0f) return glm::vec3(0.0f);
  return eval_brdf(*sp.material, sp.normal, s.wi, sp.wo) * s.Le * (cos_theta / s.pdf);
}

// Scratch space for one shading point's luminaire table, reused so that no sample allocates.
template <typename T>
std::vector<T>& scratch(std::size_t n) {
  thread_local std::vector<T> buffer;
  buffer.resize(n);
  return buffer;
}

}  // namespace

EstimatorMode parse_estimator_mode(std::string_view name) {
  return detail::parse_name(kModeNames, name, "estimator mode");
}
AlphaStrategy parse_alpha_strategy(std::string_view name) {
  return detail::parse_name(kAlphaNames, name, "alpha strategy");
}
std::string_view to_string(EstimatorMode m) { return detail::name_of(kModeNames, m); }
std::string_view to_string(AlphaStrategy a) { return detail::name_of(kAlphaNames, a); }

glm::vec3 eval_brdf(const Material& m, const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) {
  glm::vec3 f = m.albedo * (1.0f / kPi);
  if (m.specular != glm::vec3(0.0f)) {
    // Normalized Phong: (n + 2) / (2 pi) cos^n of the angle between wi and wo's mirror direction.
    const glm::vec3 r = 2.0f * glm::dot(wo, n) * n - wo;
    const float c = glm::dot(r, wi);
    if (c > 0.0f) f += m.specular * ((m.exponent + 2.0f) / (2.0f * kPi) * std::pow(c, m.exponent));
  }
  return f;
}

DirectLighting::DirectLighting(const Scene& scene, EstimatorOptions options)
    : scene_(&scene), options_(options) {
  options_.shadow_rays = std::max(1, options_.shadow_rays);
  options_.alpha_floor = std::clamp(options_.alpha_floor, 1e-6f, 1.0f);
  // `fitted` keeps its own floor; clamped as load_alpha_model would refuse it, so that a model
  // set in code cannot break the false-zero rule (floor 0) or the distribution (floor > 1).
  double& floor = options_.model.theta[kParameterFloor];
  floor = std::isfinite(floor) ? std::clamp(floor, kMinFloor, 1.0) : 1.0;
  // The union picks from a float CDF with a 24-bit number: a share floor / N_c below ~2^-24
  // could round away and never be picked (bias). Keep it at least 2^-20 (16 steps) per
  // luminaire; this changes nothing below 1049 luminaires, where kMinFloor is larger.
  floor = std::max(floor, std::min(1.0, static_cast<double>(scene.lights().size()) * 0x1p-20));
  for (int k = 0; k < kFeatureCount; ++k)
    if (options_.model.theta[k] != 0.0) fitted_features_ |= 1u << k;
  const LightSet& lights = scene.lights();
  for (std::size_t i = 0; i < lights.size(); ++i)
    if (std::holds_alternative<SunLuminaire>(lights[i])) sun_ = static_cast<std::ptrdiff_t>(i);
  const float r = scene.bounding_radius();
  sun_cross_section_ = kPi * r * r;
}

glm::vec3 DirectLighting::light_estimate(std::size_t i, const ShadingPoint& sp, glm::vec2 u,
                                    std::uint64_t& rays) const {
  const LightSample s = scene_->lights().sample(i, sp.point, sp.normal, u);
  const glm::vec3 value = unoccluded(s, sp);
  if (value == glm::vec3(0.0f)) return value;
  const Ray shadow = std::isinf(s.distance) ? Scene::spawn(sp.point, sp.normal, s.wi)
                                            : Scene::spawn_to(sp.point, sp.normal, s.point, s.normal);
  ++rays;
  return scene_->occluded(shadow) ? glm::vec3(0.0f) : value;
}

// The unnormalized alpha weight of luminaire i at sp (0 if it cannot contribute).
float DirectLighting::weight(std::size_t i, const ShadingPoint& sp, Rng& rng) const {
  const LightSet& lights = scene_->lights();
  switch (options_.alpha) {
    case AlphaStrategy::Uniform: return 1.0f;
    case AlphaStrategy::Power: return power(i);
    case AlphaStrategy::Estimate:
      return luminance(unoccluded(lights.sample_for_estimate(i, sp.point, rng.uniform2()), sp));
    case AlphaStrategy::Center: {
      // Eq. 3 at the centre as if it had been drawn by the area density (a disc for spheres).
      const LuminaireShape& l = lights[i];
      LightSample s;
      if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
        s.point = t->p0 + (t->e1 + t->e2) * (1.0f / 3.0f);
        const glm::vec3 d = s.point - sp.point;
        s.distance = glm::length(d);
        s.wi = d / s.distance;
        const float cos_l = -glm::dot(t->normal, s.wi);
        s.Le = emitted_radiance(t->emission, cos_l);
        s.pdf = s.distance * s.distance / (t->area * std::abs(cos_l));
      } else if (const auto* sp_l = std::get_if<SphereLuminaire>(&l)) {
        const glm::vec3 d = sp_l->center - sp.point;
        s.distance = glm::length(d);
        s.wi = d / s.distance;
        s.Le = emitted_radiance(sp_l->emission, 1.0f);
        s.pdf = s.distance * s.distance / (kPi * sp_l->radius * sp_l->radius);
      } else {
        const auto& sun = std::get<SunLuminaire>(l);
        s.wi = sun.direction;
        s.Le = sun.irradiance;
        s.pdf = 1.0f;
      }
      if (!std::isfinite(s.pdf)) return 0.0f;
      return luminance(unoccluded(s, sp));
    }
    case AlphaStrategy::Fitted: break;  // alphas() takes the whole table at once
  }
  return 0.0f;
}

float DirectLighting::power(std::size_t i) const {
  const float p = luminance(scene_->lights().power(i));
  return static_cast<std::ptrdiff_t>(i) == sun_ ? p * sun_cross_section_ : p;
}

void DirectLighting::features(const ShadingPoint& sp, Rng& rng,
                              std::span<LuminaireFeatures> out) const {
  features(sp, rng, out, (1u << kFeatureCount) - 1);
}

// Only the features in the mask `needed` (bit k: feature k); the others are left 0, which
// fitted_alphas multiplies by a zero exponent. The random numbers drawn are the same.
void DirectLighting::features(const ShadingPoint& sp, Rng& rng, std::span<LuminaireFeatures> out,
                              unsigned needed) const {
  auto wanted = [needed](int k) { return (needed >> k & 1u) != 0; };
  const LightSet& lights = scene_->lights();
  const bool skip_sun = options_.mode == EstimatorMode::SunPlusUnion;
  for (std::size_t i = 0; i < lights.size(); ++i) {
    LuminaireFeatures& f = out[i];
    f = LuminaireFeatures{};
    f.is_sun = static_cast<std::ptrdiff_t>(i) == sun_;
    if ((skip_sun && f.is_sun) || !lights.can_contribute(i, sp.point, sp.normal)) continue;
    f.contributes = true;
    auto& v = f.value;
    const glm::vec2 u = rng.uniform2();
    if (wanted(kFeatureEstimate)) {
      const float estimate = luminance(unoccluded(lights.sample_for_estimate(i, sp.point, u), sp));
      v[kFeatureEstimate] = std::isfinite(estimate) ? std::max(0.0f, estimate) : 0.0f;
    }
    if (wanted(kFeaturePower)) v[kFeaturePower] = power(i);
    const LuminaireShape& l = lights[i];
    if (const auto* sun = std::get_if<SunLuminaire>(&l)) {
      v[kFeatureDistance] = v[kFeatureCosLuminaire] = v[kFeatureSolidAngle] = kUndefined;
      v[kFeatureCosReceiver] = std::max(0.0f, glm::dot(sp.normal, sun->direction));
      continue;
    }
    constexpr unsigned kGeometry = 1u << kFeatureDistance | 1u << kFeatureCosReceiver |
                                   1u << kFeatureCosLuminaire | 1u << kFeatureSolidAngle;
    if ((needed & kGeometry) == 0) continue;
    glm::vec3 centre;
    if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
      centre = t->p0 + (t->e1 + t->e2) * (1.0f / 3.0f);
      if (wanted(kFeatureSolidAngle))
        v[kFeatureSolidAngle] = static_cast<float>(detail::triangle_solid_angle(*t, sp.point));
    } else {
      const auto& s = std::get<SphereLuminaire>(l);
      centre = s.center;
      // The cone's 2 pi (1 - cos) with 1 - cos = sin^2 / (1 + cos), free of cancellation.
      const float d2 = glm::dot(s.center - sp.point, s.center - sp.point);
      const float sin2 = std::min(1.0f, s.radius * s.radius / d2);
      v[kFeatureSolidAngle] = 2.0f * kPi * sin2 / (1.0f + std::sqrt(1.0f - sin2));
      v[kFeatureCosLuminaire] = 1.0f;
    }
    const glm::vec3 d = centre - sp.point;
    const float distance = glm::length(d);
    v[kFeatureDistance] = distance;
    const glm::vec3 wi = distance > 0.0f ? d / distance : sp.normal;
    v[kFeatureCosReceiver] = std::max(0.0f, glm::dot(sp.normal, wi));
    if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
      const float c = -glm::dot(t->normal, wi);
      v[kFeatureCosLuminaire] = t->emission.two_sided ? std::abs(c) : std::max(0.0f, c);
    }
  }
}

void DirectLighting::alphas(const ShadingPoint& sp, Rng& rng, std::span<float> out) const {
  const LightSet& lights = scene_->lights();
  if (options_.alpha == AlphaStrategy::Fitted) {
    std::vector<LuminaireFeatures>& f = scratch<LuminaireFeatures>(lights.size());
    std::vector<LogFeatures>& g = scratch<LogFeatures>(lights.size());
    std::vector<double>& alpha = scratch<double>(lights.size());
    features(sp, rng, f, fitted_features_);
    log_features(f, g);
    fitted_alphas<double>(f, g, options_.model.theta.data(), alpha);
    std::copy(alpha.begin(), alpha.end(), out.begin());
    return;
  }
  const bool skip_sun = options_.mode == EstimatorMode::SunPlusUnion;
  float total = 0.0f;
  int contributing = 0;
  for (std::size_t i = 0; i < lights.size(); ++i) {
    out[i] = -1.0f;  // cannot contribute
    if (skip_sun && static_cast<std::ptrdiff_t>(i) == sun_) continue;
    if (!lights.can_contribute(i, sp.point, sp.normal)) continue;
    const float w = std::max(0.0f, weight(i, sp, rng));
    out[i] = std::isfinite(w) ? w : 0.0f;
    total += out[i];
    ++contributing;
  }
  if (contributing == 0) {
    std::fill(out.begin(), out.end(), 0.0f);
    return;
  }
  // The false-zero guard mixes in a uniform floor over the luminaires that can contribute; with
  // nothing estimated (total 0) the choice is uniform over them.
  const float floor = options_.false_zero_guard ? (total > 0.0f ? options_.alpha_floor : 1.0f) : 0.0f;
  const float share = floor / static_cast<float>(contributing);
  const float scale = total > 0.0f ? (1.0f - floor) / total : 0.0f;
  for (float& a : out) a = a < 0.0f ? 0.0f : a * scale + share;
}

glm::vec3 DirectLighting::estimate(const ShadingPoint& sp, Rng& rng, std::uint64_t& rays) const {
  const LightSet& lights = scene_->lights();
  const int k = options_.shadow_rays;
  const float inv_k = 1.0f / static_cast<float>(k);
  glm::vec3 sum(0.0f);

  if (options_.mode == EstimatorMode::PerLight) {
    // Eq. 6: every luminaire, each with K samples of its own density.
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const bool contributes = lights.can_contribute(i, sp.point, sp.normal);
      for (int j = 0; j < k; ++j) {
        const glm::vec2 u = rng.uniform2();  // drawn even when skipped: later numbers stay put
        if (contributes) sum += light_estimate(i, sp, u, rays) * inv_k;
      }
    }
    return sum;
  }

  // sec. 5: the sun on its own, then the union of the rest.
  if (options_.mode == EstimatorMode::SunPlusUnion && sun_ >= 0) {
    const glm::vec2 u = rng.uniform2();
    if (lights.can_contribute(static_cast<std::size_t>(sun_), sp.point, sp.normal))
      sum += light_estimate(static_cast<std::size_t>(sun_), sp, u, rays);
  }

  // Eq. 7 and 8: alpha_i, built once for the K samples, as a running sum for the inverse CDF.
  std::vector<float>& alpha = scratch<float>(lights.size());
  alphas(sp, rng, alpha);
  float cdf = 0.0f;
  for (float& a : alpha) cdf = (a += cdf);
  const float total = cdf;
  for (int j = 0; j < k; ++j) {
    const float u_select = rng.uniform();
    const glm::vec2 u = rng.uniform2();
    if (!(total > 0.0f)) continue;
    const float target = u_select * total;
    const auto it = std::upper_bound(alpha.begin(), alpha.end(), target);
    std::size_t i = static_cast<std::size_t>(std::min(it - alpha.begin(),
                                                      static_cast<std::ptrdiff_t>(alpha.size()) - 1));
    while (i > 0 && alpha[i] == alpha[i - 1]) --i;  // never a luminaire of zero probability
    const float p = (alpha[i] - (i > 0 ? alpha[i - 1] : 0.0f)) / total;
    if (!(p > 0.0f)) continue;
    sum += light_estimate(i, sp, u, rays) * (inv_k / p);
  }
  return sum;
}

glm::vec3 estimate_direct_per_light(const Scene& scene, const ShadingPoint& sp, Rng& rng,
                                    std::uint64_t& shadow_rays) {
  EstimatorOptions options;
  options.mode = EstimatorMode::PerLight;
  return DirectLighting(scene, options).estimate(sp, rng, shadow_rays);
}

}  // namespace dl
