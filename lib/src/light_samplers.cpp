// The light samplers of light_sampler.h but the tree (light_tree.cpp): uniform and power in O(1),
// and the per-point tables of estimate, center and fitted.

#include <directlight/error.h>
#include <directlight/light_sampler.h>

#include "light_estimates.h"
#include "light_tree.h"
#include "sampling_math.h"
#include "strategy_names.h"
#include "triangle_sampling.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <vector>

namespace dl {

using detail::kPi;
using detail::luminance;

namespace {

constexpr std::pair<AlphaStrategy, std::string_view> kAlphaNames[] = {
    {AlphaStrategy::Uniform, "uniform"},   {AlphaStrategy::Power, "power"},
    {AlphaStrategy::Estimate, "estimate"}, {AlphaStrategy::Center, "center"},
    {AlphaStrategy::Fitted, "fitted"},     {AlphaStrategy::Tree, "tree"}};

// The luminaires the union chooses from: all but, in sun+union, the sun.
std::vector<std::uint32_t> union_members(const LightSet& lights, bool exclude_sun) {
  std::vector<std::uint32_t> members;
  for (std::size_t i = 0; i < lights.size(); ++i)
    if (!(exclude_sun && std::holds_alternative<SunLuminaire>(lights[i])))
      members.push_back(static_cast<std::uint32_t>(i));
  return members;
}

// Scratch space for one shading point's table, reused so that no sample allocates; `Slot` tells
// apart buffers of one type in use at once.
template <typename T, int Slot = 0>
std::vector<T>& scratch(std::size_t n) {
  thread_local std::vector<T> buffer;
  buffer.resize(n);
  return buffer;
}

// --- uniform: 1/N, O(1) ---------------------------------------------------------------------

class UniformSampler final : public LightSampler {
 public:
  UniformSampler(const LightSet& lights, bool exclude_sun)
      : members_(union_members(lights, exclude_sun)), is_member_(lights.size(), 0) {
    for (std::uint32_t i : members_) is_member_[i] = 1;
  }
  std::optional<SampledLight> sample(const LightSampleContext&, float u) const override {
    if (members_.empty()) return std::nullopt;
    const auto n = members_.size();
    const auto j = std::min(static_cast<std::size_t>(u * static_cast<float>(n)), n - 1);
    return SampledLight{members_[j], 1.0f / static_cast<float>(n)};
  }
  float pmf(const LightSampleContext&, std::size_t i) const override {
    return is_member_[i] ? 1.0f / static_cast<float>(members_.size()) : 0.0f;
  }

 private:
  std::vector<std::uint32_t> members_;
  std::vector<char> is_member_;
};

// --- power: an alias table, O(1) -------------------------------------------------------------

// Walker's alias method (Vose 1991's construction): bin j of N is taken with probability 1/N and
// then keeps j with probability q_j, else gives its alias. Exact to float rounding of q.
class PowerSampler final : public LightSampler {
 public:
  PowerSampler(const LightSet& lights, const LightSamplerOptions& options)
      : members_(union_members(lights, options.exclude_sun)), pmf_(lights.size(), 0.0f) {
    const std::size_t n = members_.size();
    if (n == 0) return;
    std::vector<double> w(n);
    double total = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const float p = luminance(lights.power(members_[j]));
      total += (w[j] = std::isfinite(p) ? std::max(0.0f, p) : 0.0f);
    }
    // The guard's floor keeps every luminaire above 0 however faint (and all-dark sets uniform).
    const double floor = total > 0 ? (options.false_zero_guard ? double(options.floor) : 0.0) : 1.0;
    for (std::size_t j = 0; j < n; ++j) {
      w[j] = (total > 0 ? (1.0 - floor) * w[j] / total : 0.0) + floor / static_cast<double>(n);
      pmf_[members_[j]] = static_cast<float>(w[j]);
    }
    bins_.resize(n);
    std::vector<std::uint32_t> small, large;
    std::vector<double> scaled(n);
    for (std::size_t j = 0; j < n; ++j) {
      scaled[j] = w[j] * static_cast<double>(n);
      (scaled[j] < 1.0 ? small : large).push_back(static_cast<std::uint32_t>(j));
    }
    while (!small.empty() && !large.empty()) {
      const std::uint32_t s = small.back(), l = large.back();
      small.pop_back();
      bins_[s] = {static_cast<float>(scaled[s]), l};
      scaled[l] -= 1.0 - scaled[s];
      if (scaled[l] < 1.0) {
        large.pop_back();
        small.push_back(l);
      }
    }
    // What is left is 1 up to rounding.
    for (std::uint32_t j : small) bins_[j] = {1.0f, j};
    for (std::uint32_t j : large) bins_[j] = {1.0f, j};
  }

  std::optional<SampledLight> sample(const LightSampleContext&, float u) const override {
    if (members_.empty()) return std::nullopt;
    const std::size_t n = members_.size();
    const float scaled = u * static_cast<float>(n);
    const std::size_t j = std::min(static_cast<std::size_t>(scaled), n - 1);
    const float v = scaled - static_cast<float>(j);  // uniform in [0, 1) within the bin
    const std::uint32_t chosen = v < bins_[j].q ? members_[j] : members_[bins_[j].alias];
    return SampledLight{chosen, pmf_[chosen]};
  }
  float pmf(const LightSampleContext&, std::size_t i) const override { return pmf_[i]; }

 private:
  struct Bin {
    float q;               // probability of keeping this bin's own luminaire
    std::uint32_t alias;   // index into members_ otherwise
  };
  std::vector<std::uint32_t> members_;
  std::vector<float> pmf_;  // per luminaire of the LightSet
  std::vector<Bin> bins_;
};

// --- estimate, center, fitted: a table per shading point, O(N) ---------------------------------

class TableSampler final : public LightSampler {
 public:
  TableSampler(const LightSet& lights, const LightSamplerOptions& options)
      : lights_(&lights), options_(options), members_(union_members(lights, options.exclude_sun)) {
    if (options_.strategy != AlphaStrategy::Fitted) return;
    // `fitted` keeps its own floor; clamped as load_alpha_model would refuse it, so that a model
    // set in code cannot break the false-zero rule (floor 0) or the distribution (floor > 1).
    double& floor = options_.model.theta[kParameterFloor];
    floor = std::isfinite(floor) ? std::clamp(floor, kMinFloor, 1.0) : 1.0;
    // The union picks with a 24-bit number: a share floor / N_c below ~2^-24 could never be
    // picked (bias). Keep it at least 2^-20 (16 steps) per luminaire; this changes nothing below
    // 1049 luminaires, where kMinFloor is larger.
    floor = std::max(floor, std::min(1.0, static_cast<double>(lights.size()) * 0x1p-20));
    for (int k = 0; k < kFeatureCount; ++k)
      if (options_.model.theta[k] != 0.0) fitted_features_ |= 1u << k;
  }

  std::optional<SampledLight> sample(const LightSampleContext& ctx, float u) const override {
    SampledLight out;
    sample_many(ctx, std::span<const float>(&u, 1), std::span<SampledLight>(&out, 1));
    if (!(out.p > 0.0f)) return std::nullopt;
    return out;
  }

  void sample_many(const LightSampleContext& ctx, std::span<const float> u,
                   std::span<SampledLight> out) const override {
    // The CDF in double: float's 2^-24 steps near 1 would misstate the shares of faint
    // luminaires among thousands.
    std::vector<double>& cdf = scratch<double>(lights_->size());
    table(ctx, cdf);
    double total = 0;
    for (double& a : cdf) total = (a += total);
    for (std::size_t j = 0; j < u.size(); ++j) {
      out[j] = SampledLight{};
      if (!(total > 0)) continue;
      const double target = static_cast<double>(u[j]) * total;
      auto it = std::upper_bound(cdf.begin(), cdf.end(), target);
      std::size_t i = static_cast<std::size_t>(
          std::min(it - cdf.begin(), static_cast<std::ptrdiff_t>(cdf.size()) - 1));
      while (i > 0 && cdf[i] == cdf[i - 1]) --i;  // never a luminaire of zero probability
      const double p = (cdf[i] - (i > 0 ? cdf[i - 1] : 0.0)) / total;
      if (p > 0) out[j] = SampledLight{static_cast<std::uint32_t>(i), static_cast<float>(p)};
    }
  }

  float pmf(const LightSampleContext& ctx, std::size_t i) const override {
    std::vector<double>& alpha = scratch<double>(lights_->size());
    table(ctx, alpha);
    return static_cast<float>(alpha[i]);
  }

  void pmfs(const LightSampleContext& ctx, std::span<float> out) const override {
    std::vector<double>& alpha = scratch<double>(lights_->size());
    table(ctx, alpha);
    std::copy(alpha.begin(), alpha.end(), out.begin());
  }

 private:
  // alpha_i at ctx for every luminaire of the set (0 outside the union).
  void table(const LightSampleContext& ctx, std::vector<double>& alpha) const {
    std::fill(alpha.begin(), alpha.end(), 0.0);
    if (options_.strategy == AlphaStrategy::Fitted) {
      std::vector<LuminaireFeatures>& f = scratch<LuminaireFeatures>(lights_->size());
      std::vector<LogFeatures>& g = scratch<LogFeatures>(lights_->size());
      luminaire_features(*lights_, options_, ctx, f, fitted_features_);
      log_features(f, g);
      fitted_alphas<double>(f, g, options_.model.theta.data(), alpha);
      return;
    }
    std::vector<double>& a = scratch<double, 1>(members_.size());
    detail::guarded_alphas(*lights_, options_, ctx, members_, a);
    for (std::size_t j = 0; j < members_.size(); ++j) alpha[members_[j]] = a[j];
  }

  const LightSet* lights_;
  LightSamplerOptions options_;
  std::vector<std::uint32_t> members_;
  unsigned fitted_features_ = 0;  // bit k: `fitted` has a nonzero exponent for feature k
};

}  // namespace

AlphaStrategy parse_alpha_strategy(std::string_view name) {
  return detail::parse_name(kAlphaNames, name, "alpha strategy");
}
std::string_view to_string(AlphaStrategy a) { return detail::name_of(kAlphaNames, a); }

void LightSampler::sample_many(const LightSampleContext& ctx, std::span<const float> u,
                               std::span<SampledLight> out) const {
  for (std::size_t j = 0; j < u.size(); ++j) out[j] = sample(ctx, u[j]).value_or(SampledLight{});
}

void LightSampler::sample_points(std::span<const LightSampleContext> ctx, std::span<const float> u,
                                 std::span<SampledLight> out) const {
  for (std::size_t j = 0; j < u.size(); ++j) out[j] = sample(ctx[j], u[j]).value_or(SampledLight{});
}

void LightSampler::pmfs(const LightSampleContext& ctx, std::span<float> out) const {
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = pmf(ctx, i);
}

std::unique_ptr<LightSampler> create_light_sampler(const LightSet& lights,
                                                   const LightSamplerOptions& options) {
  LightSamplerOptions o = options;
  o.floor = std::isfinite(o.floor) ? std::clamp(o.floor, 1e-6f, 1.0f) : 1.0f;
  switch (o.strategy) {
    case AlphaStrategy::Uniform: return std::make_unique<UniformSampler>(lights, o.exclude_sun);
    case AlphaStrategy::Power: return std::make_unique<PowerSampler>(lights, o);
    case AlphaStrategy::Tree: return detail::create_tree_sampler(lights, o);
    case AlphaStrategy::Fitted:
      // Tree x visibility: the tree the grid was fitted for, whatever tree_leaf_size says.
      if (o.model.visibility) {
        o.tree_leaf_size = o.model.visibility->tree_leaf_size;
        return detail::create_tree_sampler(lights, o);
      }
      break;
    case AlphaStrategy::Estimate:
    case AlphaStrategy::Center: break;
  }
  return std::make_unique<TableSampler>(lights, o);
}

glm::vec2 estimate_u(const glm::vec3& p, std::size_t i) {
  const std::uint64_t xy = std::uint64_t{std::bit_cast<std::uint32_t>(p.x)} << 32 |
                           std::bit_cast<std::uint32_t>(p.y);
  const std::uint64_t h =
      detail::mix64(detail::mix64(xy ^ 0x6a09e667f3bcc909ull) ^ (std::uint64_t{std::bit_cast<std::uint32_t>(p.z)} << 32 |
                                                  static_cast<std::uint32_t>(i)));
  // 24 bits each: exact floats strictly below 1.
  return {static_cast<float>(h >> 40) * 0x1p-24f,
          static_cast<float>((h >> 16) & 0xffffffu) * 0x1p-24f};
}

namespace detail {

namespace {

// Eq. 3 at the centre as if it had been drawn by the area density (a disc for spheres).
float center_weight(const LightSet& lights, const LightSampleContext& ctx, std::size_t i) {
  const LuminaireShape& l = lights[i];
  LightSample s;
  if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
    s.point = t->p0 + (t->e1 + t->e2) * (1.0f / 3.0f);
    const glm::vec3 d = s.point - ctx.p;
    s.distance = glm::length(d);
    s.wi = d / s.distance;
    const float cos_l = -glm::dot(t->normal, s.wi);
    s.Le = emitted_radiance(t->emission, cos_l);
    s.pdf = s.distance * s.distance / (t->area * std::abs(cos_l));
  } else if (const auto* sp = std::get_if<SphereLuminaire>(&l)) {
    const glm::vec3 d = sp->center - ctx.p;
    s.distance = glm::length(d);
    s.wi = d / s.distance;
    s.Le = emitted_radiance(sp->emission, 1.0f);
    s.pdf = s.distance * s.distance / (kPi * sp->radius * sp->radius);
  } else {
    const auto& sun = std::get<SunLuminaire>(l);
    s.wi = sun.direction;
    s.Le = sun.irradiance;
    s.pdf = 1.0f;
  }
  if (!std::isfinite(s.pdf)) return 0.0f;
  return luminance(unoccluded(s, ctx));
}

}  // namespace

void guarded_alphas(const LightSet& lights, const LightSamplerOptions& options,
                    const LightSampleContext& ctx, std::span<const std::uint32_t> members,
                    std::span<double> out, bool uniform_if_none) {
  double total = 0;
  int contributing = 0;
  for (std::size_t j = 0; j < members.size(); ++j) {
    const std::uint32_t i = members[j];
    out[j] = -1;  // cannot contribute
    if (!lights.can_contribute(i, ctx.p, ctx.n)) continue;
    const float w =
        options.strategy == AlphaStrategy::Center
            ? center_weight(lights, ctx, i)
            : luminance(unoccluded(lights.sample_for_estimate(i, ctx.p, estimate_u(ctx.p, i)), ctx));
    out[j] = std::isfinite(w) ? std::max(0.0f, w) : 0.0f;
    total += out[j];
    ++contributing;
  }
  if (contributing == 0) {
    const double share = uniform_if_none ? 1.0 / static_cast<double>(members.size()) : 0.0;
    std::fill(out.begin(), out.end(), share);
    return;
  }
  // The false-zero guard mixes in a uniform floor over the luminaires that can contribute; with
  // nothing estimated (total 0) the choice is uniform over them.
  const double floor = options.false_zero_guard ? (total > 0 ? double(options.floor) : 1.0) : 0.0;
  const double share = floor / contributing;
  const double scale = total > 0 ? (1.0 - floor) / total : 0.0;
  for (double& a : out) a = a < 0 ? 0.0 : a * scale + share;
}

}  // namespace detail

void luminaire_features(const LightSet& lights, const LightSamplerOptions& options,
                        const LightSampleContext& ctx, std::span<LuminaireFeatures> out,
                        unsigned needed) {
  auto wanted = [needed](int k) { return (needed >> k & 1u) != 0; };
  for (std::size_t i = 0; i < lights.size(); ++i) {
    LuminaireFeatures& f = out[i];
    f = LuminaireFeatures{};
    const LuminaireShape& l = lights[i];
    f.is_sun = std::holds_alternative<SunLuminaire>(l);
    if ((options.exclude_sun && f.is_sun) || !lights.can_contribute(i, ctx.p, ctx.n)) continue;
    f.contributes = true;
    auto& v = f.value;
    if (wanted(kFeatureEstimate)) {
      const LightSample s = lights.sample_for_estimate(i, ctx.p, estimate_u(ctx.p, i));
      const float estimate = luminance(detail::unoccluded(s, ctx));
      v[kFeatureEstimate] = std::isfinite(estimate) ? std::max(0.0f, estimate) : 0.0f;
    }
    if (wanted(kFeaturePower)) v[kFeaturePower] = luminance(lights.power(i));
    if (const auto* sun = std::get_if<SunLuminaire>(&l)) {
      v[kFeatureDistance] = v[kFeatureCosLuminaire] = v[kFeatureSolidAngle] = kUndefined;
      v[kFeatureCosReceiver] = std::max(0.0f, glm::dot(ctx.n, sun->direction));
      continue;
    }
    constexpr unsigned kGeometry = 1u << kFeatureDistance | 1u << kFeatureCosReceiver |
                                   1u << kFeatureCosLuminaire | 1u << kFeatureSolidAngle;
    if ((needed & kGeometry) == 0) continue;
    glm::vec3 centre;
    if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
      centre = t->p0 + (t->e1 + t->e2) * (1.0f / 3.0f);
      if (wanted(kFeatureSolidAngle))
        v[kFeatureSolidAngle] = static_cast<float>(detail::triangle_solid_angle(*t, ctx.p));
    } else {
      const auto& s = std::get<SphereLuminaire>(l);
      centre = s.center;
      // The cone's 2 pi (1 - cos) with 1 - cos = sin^2 / (1 + cos), free of cancellation.
      const float d2 = glm::dot(s.center - ctx.p, s.center - ctx.p);
      const float sin2 = std::min(1.0f, s.radius * s.radius / d2);
      v[kFeatureSolidAngle] = 2.0f * kPi * sin2 / (1.0f + std::sqrt(1.0f - sin2));
      v[kFeatureCosLuminaire] = 1.0f;
    }
    const glm::vec3 d = centre - ctx.p;
    const float distance = glm::length(d);
    v[kFeatureDistance] = distance;
    const glm::vec3 wi = distance > 0.0f ? d / distance : ctx.n;
    v[kFeatureCosReceiver] = std::max(0.0f, glm::dot(ctx.n, wi));
    if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
      const float c = -glm::dot(t->normal, wi);
      v[kFeatureCosLuminaire] = t->emission.two_sided ? std::abs(c) : std::max(0.0f, c);
    }
  }
}

}  // namespace dl
