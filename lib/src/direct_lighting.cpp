#include <directlight/direct_lighting.h>
#include <directlight/error.h>

#include "light_estimates.h"
#include "ray_offset.h"
#include "sampler_batch.h"
#include "sphere_sampling.h"
#include "triangle_sampling.h"
#include "sampling_math.h"
#include "strategy_names.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace dl {

namespace {

constexpr std::pair<EstimatorMode, std::string_view> kModeNames[] = {
    {EstimatorMode::PerLight, "per-light"},
    {EstimatorMode::Union, "union"},
    {EstimatorMode::SunPlusUnion, "sun+union"},
    {EstimatorMode::Auto, "auto"}};

// f = 1/pi: what a shading point without a Bsdf reflects.
class WhiteLambert final : public Bsdf {
 public:
  glm::vec3 eval(const glm::vec3&, const glm::vec3&, const glm::vec3&) const override {
    return glm::vec3(1.0f / detail::kPi);
  }
};
const WhiteLambert kWhite;

// Veach's power heuristic (beta = 2) for a sample of density a against the other strategy's b,
// each already multiplied by its number of samples.
float power_heuristic(float a, float b) {
  const float a2 = a * a, b2 = b * b;
  return a2 / (a2 + b2);
}

// f where it is the same toward every direction (Bsdf::constant()), 1/pi without a Bsdf.
std::optional<glm::vec3> constant_f(const LightSampleContext& ctx) {
  return ctx.bsdf ? ctx.bsdf->constant() : glm::vec3(1.0f / detail::kPi);
}

// Where MIS draws BSDF samples: at points whose reflection has a glossy lobe, or may have one
// (a Bsdf without a bound). A Lambertian point is light-sampled alone: its BSDF samples would
// carry weights near 0 there (the light densities are far sharper than the cosine) at the cost of
// a ray each. Decided per point, so that both strategies of a point weigh each other.
bool glossy(const LightSampleContext& ctx) {
  if (!ctx.bsdf) return false;  // Lambertian of albedo 1
  const std::optional<ReflectionBound> b = ctx.bsdf->bound();
  return !b || b->specular > 0.0f;
}

std::ptrdiff_t find_sun(const LightSet& lights) {
  for (std::size_t i = 0; i < lights.size(); ++i)
    if (std::holds_alternative<SunLuminaire>(lights[i])) return static_cast<std::ptrdiff_t>(i);
  return -1;
}

}  // namespace

EstimatorMode parse_estimator_mode(std::string_view name) {
  return detail::parse_name(kModeNames, name, "estimator mode");
}
std::string_view to_string(EstimatorMode m) { return detail::name_of(kModeNames, m); }

EstimatorMode resolve_mode(EstimatorMode m, const LightSet& lights, AlphaStrategy alpha) {
  if (m != EstimatorMode::Auto) return m;
  if (find_sun(lights) >= 0) return EstimatorMode::SunPlusUnion;
  return alpha == AlphaStrategy::Tree && lights.size() <= kAutoPerLightMax ? EstimatorMode::PerLight
                                                                             : EstimatorMode::Union;
}

DirectLighting::DirectLighting(const Scene& scene, EstimatorOptions options)
    : scene_(&scene),
      lights_(std::make_shared<const LightSet>(scene.lights().with_densities(options.densities))),
      options_(options),
      sun_(find_sun(scene.lights())) {
  options_.mode = resolve_mode(options_.mode, scene.lights(), options_.alpha);
  options_.shadow_rays = std::max(1, options_.shadow_rays);
  if (options_.sun_rays < 1 || options_.sun_rays > kMaxSunRays)
    throw Error("sun rays " + std::to_string(options_.sun_rays) + " is outside [1, " +
                std::to_string(kMaxSunRays) + "]");
  options_.alpha_floor = std::clamp(options_.alpha_floor, 1e-6f, 1.0f);
  LightSamplerOptions& s = sampler_options_;
  s.strategy = options_.alpha;
  s.exclude_sun = options_.mode == EstimatorMode::SunPlusUnion;
  s.false_zero_guard = options_.false_zero_guard;
  s.floor = options_.alpha_floor;
  s.model = options_.model;
  s.tree_leaf_size = options_.tree_leaf_size;
  sampler_ = create_light_sampler(*lights_, s);
}

LightSampleContext DirectLighting::context(const ShadingPoint& sp) {
  LightSampleContext ctx;
  ctx.p = sp.point;
  ctx.n = sp.normal;
  ctx.wo = sp.wo;
  ctx.bsdf = sp.bsdf;
  return ctx;
}

bool DirectLighting::shadow_ray(std::size_t i, const LightSampleContext& ctx, glm::vec2 u,
                                float weight, ShadowRay& out, float strategy) const {
  return shadow_ray(i, ctx, lights_->sample(i, ctx.p, ctx.n, u), weight, out, strategy);
}

bool DirectLighting::shadow_ray(std::size_t i, const LightSampleContext& ctx, const LightSample& s,
                                float weight, ShadowRay& out, float strategy) const {
  const glm::vec3 value = detail::unoccluded(s, ctx);
  if (value == glm::vec3(0.0f)) return false;
  if (strategy > 0.0f && !s.is_delta) {
    const Bsdf& f = ctx.bsdf ? *ctx.bsdf : kWhite;
    const float k = static_cast<float>(options_.shadow_rays);
    weight *= power_heuristic(strategy * s.pdf, k * f.pdf(ctx.n, s.wi, ctx.wo));
  }
  if (std::isinf(s.distance))
    detail::spawn(ctx.p, ctx.n, s.wi, out.ray);
  else
    detail::spawn_to(ctx.p, ctx.n, s.point, s.normal, out.ray);
  out.value = value * weight;
  out.light = static_cast<std::uint32_t>(i);
  return true;
}

glm::vec3 DirectLighting::light_estimate(std::size_t i, const ShadingPoint& sp, glm::vec2 u,
                                         std::uint64_t& rays) const {
  ShadowRay q;
  if (!shadow_ray(i, context(sp), u, 1.0f, q, 0.0f)) return glm::vec3(0.0f);
  ++rays;
  return scene_->occluded(q.ray) ? glm::vec3(0.0f) : q.value;
}

void DirectLighting::features(const ShadingPoint& sp, std::span<LuminaireFeatures> out) const {
  luminaire_features(*lights_, sampler_options_, context(sp), out);
}

void DirectLighting::alphas(const ShadingPoint& sp, std::span<float> out) const {
  sampler_->pmfs(context(sp), out);
}

glm::vec3 DirectLighting::bsdf_samples(const LightSampleContext& ctx, Sampler& sampler,
                                       std::uint64_t& traced) const {
  const LightSet& lights = *lights_;
  const Bsdf& bsdf = ctx.bsdf ? *ctx.bsdf : kWhite;
  const int k = options_.shadow_rays;
  const float kf = static_cast<float>(k);
  glm::vec3 sum(0.0f);
  for (int j = 0; j < k; ++j) {
    const BsdfSample b = bsdf.sample(ctx.n, ctx.wo, sampler.get2d());
    const float cos_theta = glm::dot(ctx.n, b.wi);
    if (!(b.pdf > 0.0f) || cos_theta <= 0.0f || b.f == glm::vec3(0.0f)) continue;
    ++traced;
    const std::optional<SurfaceHit> hit = scene_->intersect(Scene::spawn(ctx.p, ctx.n, b.wi));
    std::size_t i;
    glm::vec3 Le;
    if (hit) {
      if (hit->luminaire < 0) continue;
      i = static_cast<std::size_t>(hit->luminaire);
      Le = scene_->emitted(*hit, b.wi);
    } else {
      if (sun_ < 0) continue;  // the sky is black
      i = static_cast<std::size_t>(sun_);
      Le = std::get<SunLuminaire>(lights[i]).radiance;
    }
    // The light strategy that draws luminaire i: with its number of samples and the choice's
    // probability (the union's pmf; 1 for per-light and sun+union's sun). A ray that hits a
    // luminaire whose pdf() along it is 0 grazes its edge or silhouette, within float rounding,
    // where the light samples' density is not 0: weighed 1 it would carry a whole sample's
    // value (seen: fireflies at sphere silhouettes); dropped, it loses a set of measure zero.
    const float light_pdf = lights.pdf(i, ctx.p, ctx.n, b.wi);
    if (Le == glm::vec3(0.0f) || !(light_pdf > 0.0f)) continue;
    float light = kf * light_pdf;
    if (options_.mode == EstimatorMode::SunPlusUnion && i == static_cast<std::size_t>(sun_))
      light = static_cast<float>(options_.sun_rays) * light_pdf;
    else if (options_.mode != EstimatorMode::PerLight)
      light *= sampler_->pmf(ctx, i);
    sum += b.f * Le * (cos_theta / b.pdf * power_heuristic(kf * b.pdf, light) / kf);
  }
  return sum;
}

// Every shadow ray is handed to emit(write), write(ShadowRay&) filling one in place and saying
// whether it carries anything: the emitter gives it its slot (a ray copied into a vector from a
// local was read back in 16-byte pieces just after being stored field by field, a stall per ray).

template <typename Emit>
void DirectLighting::sun_rays(const LightSampleContext& ctx, bool f_varies, glm::vec3 f, Sampler& sampler,
                              const glm::vec2* drawn, bool glossy_point, bool mis, Emit&& emit) const {
  // The sun's S rays take one stratified set of points (Sampler::get2d_set): a pixel's spp x S
  // points of one net resolve its penumbrae far better than S paired ones (sunroom, 4 rays:
  // 0.24x the variance at 64 spp, 0.12x at 16; bench/README.md, "The sun's rays").
  // A lone ray's point, at a Lambertian point, is stratified together with the pixel jitter
  // (Sampler::get2d_with_first): its penumbrae are edges in both at once. Against get2d
  // (bench/sampler_pairing.md, sunroom): 0.47-0.92x the variance at 8 to 64 spp, but 1.2-1.4x
  // at 4 spp. Not at glossy points, where area luminaires' points lost 1.3x with it (their own
  // 2D stratification matters more to a highlight), nor for area luminaires elsewhere: they
  // lost 1.2-2.5x at 8 and 24 spp (Sobol's dimensions 2 and 3 are not a (0, m, 2)-net for
  // most m) for 0.44-0.96x at 64.
  const auto sun = static_cast<std::size_t>(sun_);
  const int n = options_.sun_rays;
  const bool contributes = lights_->can_contribute(sun, ctx.p, ctx.n);
  const auto sun_ray = [&](glm::vec2 u, float count) {
    if (contributes)
      emit([&](ShadowRay& q) { return shadow_ray(sun, ctx, u, 1.0f / count, q, mis ? count : 0.0f); });
  };
  if (n == 1) {
    sun_ray(glossy_point ? sampler.get2d() : sampler.get2d_with_first(), 1.0f);
  } else {
    glm::vec2 own[kMaxSunRays];
    const glm::vec2* u = drawn;
    if (!u) {
      sampler.get2d_set(std::span<glm::vec2>(own, static_cast<std::size_t>(n)));
      u = own;
    }
    const auto& s = std::get<SunLuminaire>((*lights_)[sun]);
    const float count = static_cast<float>(n);
    int j = 0;
    if (contributes && s.one_minus_cos > 0.0f) {
      // Four directions at a time in SIMD lanes (the LightSet's samples to the bit), and without
      // MIS their rays too: shadow_ray's steps lane by lane, the same rays to the bit.
      LightSample sample;
      sample.distance = std::numeric_limits<float>::infinity();
      sample.Le = s.radiance;
      sample.pdf = 1.0f / (2.0f * detail::kPi * s.one_minus_cos);
      detail::LightSample4 lanes;
      lanes.point = detail::V4{};
      lanes.Le = detail::splat4(sample.Le);
      lanes.distance = detail::splat4(sample.distance);
      lanes.pdf = detail::splat4(sample.pdf);
      // Every lit direction is above the tangent plane: spawn() leaves along n for each.
      Ray from;
      detail::spawn(ctx.p, ctx.n, ctx.n, from);
      const float weight = 1.0f / count;
      for (; j + 4 <= n; j += 4) {
        const detail::V4 wi = detail::sample_cone4(s.direction, s.one_minus_cos,
                                                   detail::f4{u[j].x, u[j + 1].x, u[j + 2].x, u[j + 3].x},
                                                   detail::f4{u[j].y, u[j + 1].y, u[j + 2].y, u[j + 3].y});
        if (mis) {
          for (int l = 0; l < 4; ++l) {
            sample.wi = detail::lane(wi, l);
            sample.normal = -sample.wi;
            emit([&](ShadowRay& q) { return shadow_ray(sun, ctx, sample, weight, q, count); });
          }
          continue;
        }
        lanes.wi = wi;
        lanes.normal = -wi;
        detail::f4 cos_theta;
        detail::m4 live = detail::reaches4(lanes, detail::splat4(ctx.n), cos_theta);
        glm::vec3 fl[4];
        for (int l = 0; l < 4; ++l)
          fl[l] = detail::lane_f(f_varies, f, ctx, wi, l, live[l]);
        const detail::V4 value = detail::unoccluded4(lanes, detail::gather4(fl), cos_theta, live) * detail::splat4(weight);
        for (int l = 0; l < 4; ++l)
          if (live[l])
            emit([&](ShadowRay& q) {
              q.ray.origin = from.origin;
              q.ray.direction = detail::lane(wi, l);
              q.ray.tmax = from.tmax;
              q.value = detail::lane(value, l);
              q.light = static_cast<std::uint32_t>(sun);
              return true;
            });
      }
    }
    for (; j < n; ++j) sun_ray(u[j], count);
  }
}

template <typename Emit>
glm::vec3 DirectLighting::generate(const ShadingPoint& sp, Sampler& sampler, std::uint64_t& traced,
                                   Emit&& emit) const {
  const LightSet& lights = *lights_;
  const LightSampleContext ctx = context(sp);
  const int k = options_.shadow_rays;
  const float kf = static_cast<float>(k), inv_k = 1.0f / kf;
  const bool glossy_point = glossy(ctx);
  const bool mis = options_.mis && glossy_point;
  const float light_count = mis ? kf : 0.0f;  // the light strategies' sample counts; 0: no MIS

  if (options_.mode == EstimatorMode::PerLight) {
    // Eq. 6: every luminaire, each with K samples of its own density.
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const bool contributes = lights.can_contribute(i, sp.point, sp.normal);
      for (int j = 0; j < k; ++j) {
        // Drawn even when skipped: dimensions stay put. Paired with the pixel jitter at a
        // Lambertian point where the render loop drew it for that (Sampler::get2d_paired).
        const glm::vec2 u = glossy_point ? sampler.get2d() : sampler.get2d_paired();
        if (contributes) emit([&](ShadowRay& q) { return shadow_ray(i, ctx, u, inv_k, q, light_count); });
      }
    }
    return mis ? bsdf_samples(ctx, sampler, traced) : glm::vec3(0.0f);
  }

  // sec. 5: the sun on its own, then the union of the rest.
  if (options_.mode == EstimatorMode::SunPlusUnion && sun_ >= 0) {
    const std::optional<glm::vec3> f = constant_f(ctx);
    sun_rays(ctx, !f, f.value_or(glm::vec3(0.0f)), sampler, nullptr, glossy_point, mis, emit);
  }

  // Eq. 7 and 8: K luminaires from the sampler, each with a point of its own density, weighed
  // by 1 / (K alpha_i). One 3D dimension per sample: the choice and the point on the chosen
  // luminaire stratified together.
  if (k == 1) {
    // The common case on its own: the batch's arrays below cost more to clear than one choice.
    const glm::vec3 u = sampler.get3d();
    if (const std::optional<SampledLight> c = sampler_->sample(ctx, u.x))
      union_ray(ctx, *c, {u.y, u.z}, inv_k, light_count, emit);
  } else {
    // Asked in batches, so that a table strategy builds its table once.
    constexpr int kBatch = 16;
    float u_select[kBatch];
    glm::vec2 u_point[kBatch];
    SampledLight chosen[kBatch];
    for (int j0 = 0; j0 < k; j0 += kBatch) {
      const int m = std::min(kBatch, k - j0);
      for (int j = 0; j < m; ++j) {
        const glm::vec3 u = sampler.get3d();
        u_select[j] = u.x;
        u_point[j] = {u.y, u.z};
      }
      sampler_->sample_many(ctx, std::span<const float>(u_select, m), std::span<SampledLight>(chosen, m));
      for (int j = 0; j < m; ++j) union_ray(ctx, chosen[j], u_point[j], inv_k, light_count, emit);
    }
  }
  return mis ? bsdf_samples(ctx, sampler, traced) : glm::vec3(0.0f);
}

template <typename Emit>
void DirectLighting::union_ray(const LightSampleContext& ctx, const SampledLight& c, glm::vec2 u,
                               float inv_k, float light_count, Emit&& emit) const {
  if (c.p > 0.0f)
    emit([&](ShadowRay& q) { return shadow_ray(c.index, ctx, u, inv_k / c.p, q, light_count * c.p); });
}

glm::vec3 DirectLighting::shadow_rays(const ShadingPoint& sp, Sampler& sampler,
                                      std::vector<ShadowRay>& out, std::uint64_t& traced) const {
  return generate(sp, sampler, traced, [&](auto&& write) {
    if (!write(out.emplace_back())) out.pop_back();
  });
}

void DirectLighting::shadow_rays(std::span<const ShadingPoint> points, std::span<Sampler* const> samplers,
                                 std::vector<ShadowRay>& out, std::vector<std::uint32_t>& owners,
                                 std::span<glm::vec3> resolved, std::uint64_t& traced) const {
  const LightSet& lights = *lights_;
  const bool per_light = options_.mode == EstimatorMode::PerLight && options_.shadow_rays == 1;
  constexpr std::size_t kChunk = 64;
  // The union's K choices of all points at once: the tree's descents interleaved. K > 1 only for
  // the strategies without a table per point (sample_many builds an O(N) one once for K).
  const int k_rays = options_.shadow_rays;
  const AlphaStrategy alpha = options_.alpha;
  const bool cheap_choice = alpha == AlphaStrategy::Tree || alpha == AlphaStrategy::Uniform ||
                            alpha == AlphaStrategy::Power;
  const bool choices = options_.mode != EstimatorMode::PerLight &&
                       (k_rays == 1 || (cheap_choice && k_rays <= static_cast<int>(kChunk)));
  const auto kc = static_cast<std::size_t>(k_rays);
  const std::size_t chunk = choices ? kChunk / kc : kChunk;  // points per chunk
  const float kf = static_cast<float>(k_rays), inv_k = 1.0f / kf;
  const bool sun = options_.mode == EstimatorMode::SunPlusUnion && sun_ >= 0;
  LightSampleContext ctx[kChunk];
  bool glossy_at[kChunk];
  // Per-light's Lambertian points: f where it is constant (Bsdf::constant(); not kept as an
  // optional: copied whole after being stored in pieces, it stalled), else varies_at.
  glm::vec3 f_at[kChunk];
  bool varies_at[kChunk];
  // The last Bsdf asked, and its answers: a batch's points are a few pixels', mostly of one.
  const Bsdf* known = nullptr;
  bool known_glossy = false, known_varies = false;
  glm::vec3 known_f(1.0f / detail::kPi);
  std::uint32_t simple[kChunk];  // per-light's Lambertian points
  std::uint32_t drawing[kChunk];  // the union's: each point once per choice
  float u_select[kChunk];
  glm::vec2 u_point[kChunk];
  SampledLight chosen[kChunk];
  // The emitter of point j's rays: each written in its place in `out` (copied there from a
  // local, it was read back in 16-byte pieces just after being stored field by field: a stall
  // per ray), and kept with j beside it if it carries anything.
  const auto emitter = [&](std::uint32_t j) {
    return [&out, &owners, j](auto&& write) {
      if (write(out.emplace_back()))
        owners.push_back(j);
      else
        out.pop_back();
    };
  };
  // The sun's sets of points (Sampler::get2d_set) of a chunk's points, drawn together where
  // there are a few a point (they are the points' next dimension: every point draws one).
  constexpr int kBatchedSunRays = 8;
  const auto sun_count = static_cast<std::size_t>(options_.sun_rays);
  const bool sun_sets = choices && sun && sun_count > 1 && sun_count <= kBatchedSunRays;
  glm::vec2 sun_u[kChunk * kBatchedSunRays];
  for (std::size_t j0 = 0; j0 < points.size(); j0 += chunk) {
    const std::size_t m = std::min(chunk, points.size() - j0);
    std::size_t n = 0;
    if (sun_sets) {
      for (std::size_t k = 0; k < m; ++k) drawing[k] = static_cast<std::uint32_t>(j0 + k);
      detail::SamplerBatch::get2d_set(samplers.data(), drawing, m, sun_count, sun_u);
    }
    for (std::size_t k = 0; k < m; ++k) {
      const auto j = static_cast<std::uint32_t>(j0 + k);
      LightSampleContext& c = ctx[k];  // context(points[j]), field by field: no copy
      c.p = points[j].point;
      c.n = points[j].normal;
      c.wo = points[j].wo;
      c.bsdf = points[j].bsdf;
      if (c.bsdf != known) {
        known = c.bsdf;
        known_glossy = glossy(c);
        const std::optional<glm::vec3> f = constant_f(c);
        known_varies = !f;
        if (f) known_f = *f;
      }
      glossy_at[k] = known_glossy;
      f_at[k] = known_f;
      varies_at[k] = known_varies;
      if (per_light && !glossy_at[k]) {
        simple[n++] = j;
      } else if (choices) {
        // generate()'s first steps: the sun's rays, and (drawn below, for all points at once)
        // the union's numbers.
        if (sun)
          sun_rays(c, known_varies, known_f, *samplers[j],
                   sun_sets ? &sun_u[k * sun_count] : nullptr, glossy_at[k],
                   options_.mis && glossy_at[k], emitter(j));
        for (std::size_t r = 0; r < kc; ++r) drawing[k * kc + r] = j;
      } else {
        resolved[j] += generate(points[j], *samplers[j], traced, emitter(j));
      }
    }
    // A sample of luminaire i from point j made into its shadow ray as shadow_ray() makes it (no
    // MIS), with the union's weight 1 / (K alpha) or per-light's 1.
    const auto finish = [&](std::size_t i, std::uint32_t j, const LightSample& s, float weight) {
      emitter(j)([&](ShadowRay& q) { return shadow_ray(i, ctx[j - j0], s, weight, q, 0.0f); });
    };
    constexpr int kLanes = detail::kWidth;  // sample_triangle4's and sample_solid_angle4's
    // finish(light[l], at[l], s's lane l, weight[l]) for the four lanes: the same rays to the bit.
    // Per-light's call passes one luminaire and no weight (std::nullptr_t), which its loop need
    // not keep (with them: 1.01x its instructions).
    const auto finish4 = [&](const auto& light, const std::uint32_t (&at)[kLanes], const detail::V4& p,
                             const detail::V4& normals, const detail::LightSample4& s,
                             const auto& weight) __attribute__((always_inline)) {
      constexpr bool kOne = std::is_same_v<std::decay_t<decltype(weight)>, std::nullptr_t>;
      const auto light_of = [&](int l) -> std::uint32_t {
        if constexpr (kOne) return static_cast<std::uint32_t>(light); else return light[l];
      };
      const auto weight_of = [&](int l) -> float {
        if constexpr (kOne) return 1.0f; else return weight[l];
      };
      detail::f4 cos_theta;
      detail::m4 live = detail::reaches4(s, normals, cos_theta);
      glm::vec3 f[kLanes];
      for (int l = 0; l < kLanes; ++l) {
        const std::size_t k = at[l] - j0;
        f[l] = detail::lane_f(varies_at[k], f_at[k], ctx[k], s.wi, l, live[l]);
      }
      detail::V4 value = detail::unoccluded4(s, detail::gather4(f), cos_theta, live);
      if constexpr (!kOne) value = value * weight;
      detail::V4 origin, direction;
      detail::spawn_to4(p, normals, s.point, s.normal, origin, direction);
      for (int l = 0; l < kLanes; ++l) {
        if (!live[l]) continue;
        if (std::isinf(s.distance[l])) {  // beyond float range: shadow_ray's ray along a direction
          finish(light_of(l), at[l], s.get(l), weight_of(l));
          continue;
        }
        ShadowRay& q = out.emplace_back();
        q.ray.origin = detail::lane(origin, l);
        q.ray.direction = detail::lane(direction, l);
        q.ray.tmax = detail::kSpawnToTmax;
        q.value = detail::lane(value, l);
        q.light = light_of(l);
        owners.push_back(at[l]);
      }
    };
    if (choices) {
      // Out of line: inlined, it cost the per-light loop below registers (1.03x its instructions).
      const auto union_part = [&]() __attribute__((noinline)) {
        // ... and its last: the union's rays (weighed as generate() weighs them), the BSDF samples.
        // (Every point of the chunk takes this path.)
        const std::size_t n_choices = m * kc;
        glm::vec3 numbers[kChunk];
        detail::SamplerBatch::get3d(samplers.data(), drawing, n_choices, numbers);
        for (std::size_t q = 0; q < n_choices; ++q) {
          u_select[q] = numbers[q].x;
          u_point[q] = {numbers[q].y, numbers[q].z};
        }
        const std::span<const float> u(u_select, n_choices);
        const std::span<SampledLight> out_choices(chosen, n_choices);
        if (kc == 1) {
          sampler_->sample_points(std::span<const LightSampleContext>(ctx, m), u, out_choices);
        } else {
          LightSampleContext repeated[kChunk];  // each point's context once per choice
          for (std::size_t k = 0; k < n_choices; ++k) repeated[k] = ctx[k / kc];
          sampler_->sample_points(std::span<const LightSampleContext>(repeated, n_choices), u, out_choices);
        }
        // One choice a point: its triangles' samples four points at a time in SIMD lanes, each
        // lane its own triangle, made into shadow rays in them (the same rays to the bit; a
        // point's rays keep their order, its sun's first). The rest, and MIS, one by one.
        const TriangleLuminaire* triangle[kLanes];
        glm::vec3 x[kLanes], normal[kLanes];
        glm::vec2 uv[kLanes];
        TriangleSampling kind[kLanes];
        std::uint32_t at[kLanes], light[kLanes];
        detail::f4 weight;
        int pending = 0;
        for (std::size_t k = 0; k < m; ++k) {
          const auto j = static_cast<std::uint32_t>(j0 + k);
          const bool mis = options_.mis && glossy_at[k];
          const SampledLight& c = chosen[k * kc];
          const bool lane = kc == 1 && !mis && c.p > 0.0f;
          const auto* t = lane ? std::get_if<TriangleLuminaire>(&lights[c.index]) : nullptr;
          if (t) {
            triangle[pending] = t;
            x[pending] = ctx[k].p;
            normal[pending] = ctx[k].n;
            uv[pending] = u_point[k];
            kind[pending] = lights.triangle_density(c.index, ctx[k].p);
            at[pending] = j;
            light[pending] = c.index;
            weight[pending] = inv_k / c.p;
            if (++pending == kLanes) {
              detail::LightSample4 drawn;
              detail::sample_triangle4(triangle, kind, x, uv, drawn);
              finish4(light, at, detail::gather4(x), detail::gather4(normal), drawn, weight);
              pending = 0;
            }
            continue;
          }
          for (std::size_t r = 0; r < kc; ++r)
            union_ray(ctx[k], chosen[k * kc + r], u_point[k * kc + r], inv_k, mis ? kf : 0.0f, emitter(j));
          if (mis) resolved[j] += bsdf_samples(ctx[k], *samplers[j], traced);
        }
        for (int l = 0; l < pending; ++l)
          finish(light[l], at[l], lights.sample(light[l], x[l], normal[l], uv[l]), weight[l]);
      };
      union_part();
      continue;
    }
    if (n == 0) continue;
    // The points' positions and normals by coordinate, for the luminaires' tests four points at
    // a time (the last group's idle lanes repeat its last point).
    alignas(16) float soa[6][kChunk + 4];  // rows of a multiple of four
    for (std::size_t k = 0; k < (n + 3) / 4 * 4; ++k) {
      const LightSampleContext& c = ctx[simple[std::min(k, n - 1)] - j0];
      soa[0][k] = c.p.x, soa[1][k] = c.p.y, soa[2][k] = c.p.z;
      soa[3][k] = c.n.x, soa[4][k] = c.n.y, soa[5][k] = c.n.z;
    }
    const auto lanes_at = [&](int first, std::size_t k) {
      const auto load = [&](int c) { return detail::f4(_mm_load_ps(&soa[c][k])); };
      return detail::V4{load(first), load(first + 1), load(first + 2)};
    };
    // Eq. 6 as generate() evaluates it at these points, luminaire by luminaire: each point draws
    // its luminaires' numbers in the same order, and a triangle's samples (area, spherical) and
    // a sphere's solid-angle ones are taken four points at a time in SIMD lanes and made into
    // shadow rays in them (the same rays to the bit).
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const auto* triangle = std::get_if<TriangleLuminaire>(&lights[i]);
      const auto* sphere = std::get_if<SphereLuminaire>(&lights[i]);
      const bool lanes = triangle || (sphere && lights.options().spheres == SphereSampling::SolidAngle);
      const TriangleSampling density = lights.options().triangles;
      const glm::vec4 reach = triangle ? detail::auto_reach(*triangle) : glm::vec4(0.0f);
      glm::vec3 x[kLanes], normal[kLanes];
      glm::vec2 u[kLanes];
      TriangleSampling kind[kLanes];
      std::uint32_t at[kLanes];
      int pending = 0;
      glm::vec2 numbers[kChunk];  // every point's, even those skipped: dimensions stay put
      detail::SamplerBatch::get2d_paired(samplers.data(), simple, n, numbers);
      int contributes = 0, spherical = 0;  // a triangle's tests of four points, as bits
      for (std::size_t k = 0; k < n; ++k) {
        const std::uint32_t j = simple[k];
        const LightSampleContext& c = ctx[j - j0];
        const glm::vec2 uj = numbers[k];
        const int bit = 1 << (k % kLanes);
        if (triangle && bit == 1) {
          const detail::V4 xs = lanes_at(0, k);
          contributes = detail::can_contribute4(*triangle, xs, lanes_at(3, k));
          spherical = density == TriangleSampling::Auto ? detail::auto_spherical4(reach, xs) : 0;
        }
        if (!(triangle ? (contributes & bit) != 0 : lights.can_contribute(i, c.p, c.n))) continue;
        if (!lanes) {
          finish(i, j, lights.sample(i, c.p, c.n, uj), 1.0f);
          continue;
        }
        x[pending] = c.p;
        normal[pending] = c.n;
        u[pending] = uj;
        if (triangle)
          kind[pending] = density != TriangleSampling::Auto ? density
                          : spherical & bit                  ? TriangleSampling::Spherical
                                                             : TriangleSampling::Area;
        at[pending++] = j;
        if (pending == kLanes) {
          detail::LightSample4 drawn;
          if (triangle)
            detail::sample_triangle4(*triangle, kind, x, u, drawn);
          else
            detail::sample_solid_angle4(*sphere, x, u, drawn);
          finish4(i, at, detail::gather4(x), detail::gather4(normal), drawn, nullptr);
          pending = 0;
        }
      }
      for (int l = 0; l < pending; ++l) finish(i, at[l], lights.sample(i, x[l], ctx[at[l] - j0].n, u[l]), 1.0f);
    }
  }
}

glm::vec3 DirectLighting::estimate(const ShadingPoint& sp, Sampler& sampler,
                                   std::uint64_t& rays) const {
  glm::vec3 sum(0.0f);
  const glm::vec3 traced = generate(sp, sampler, rays, [&](auto&& write) {
    ShadowRay q;
    if (!write(q)) return;
    ++rays;
    if (!scene_->occluded(q.ray)) sum += q.value;
  });
  return sum + traced;
}

glm::vec3 estimate_direct_per_light(const Scene& scene, const ShadingPoint& sp, Sampler& sampler,
                                    std::uint64_t& shadow_rays) {
  EstimatorOptions options;
  options.mode = EstimatorMode::PerLight;
  options.alpha = AlphaStrategy::Uniform;  // unused: no table to build
  return DirectLighting(scene, options).estimate(sp, sampler, shadow_rays);
}

}  // namespace dl
