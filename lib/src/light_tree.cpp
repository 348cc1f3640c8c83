// The light tree: O(log N) luminaire choice for many luminaires.
//
// Every node bounds its luminaires: the box of their positions, a cone holding their emitting
// normals (spheres: every direction), their summed peak intensity and the smallest cos^m exponent
// of their emission. At a shading point a node's importance is a bound of its unoccluded
// contribution (the intensity at the most favourable angle of the bounds, over the squared
// distance, times the receiver's cosine bound and, for Phong, a bound of the lobe), as in Conty
// Estevez & Kulla 2018 and pbrt-v4's BVHLightSampler. The descent picks a child by importance,
// and below `tree_leaf_size` luminaires the cluster's luminaire by the paper's estimate (Eq. 3
// with V = 1), with the false-zero guard. The build is top-down over 12 bins per axis with the
// surface-area-orientation cost, O(N log N).
//
// The false-zero rule: a node's importance is "impossible" only where its bounds prove that none
// of its luminaires can contribute (the whole box behind the tangent plane, or every normal of
// the cone facing away from x); every other child keeps at least kDescentFloor / 2 of its
// parent's probability, so every luminaire that can contribute has pmf > 0.

#include <directlight/error.h>

#include "light_estimates.h"
#include "light_tree.h"
#include "sampling_math.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

namespace dl::detail {
namespace {

// The share of a parent's probability each possible child keeps however unimportant: small, as
// it compounds over the ~log2(N) levels (0.99^17 of the mass follows the importances at 10^6).
constexpr double kDescentFloor = 0.01;
constexpr int kBins = 12;
constexpr int kMaxSahDepth = 48;  // below it, median splits: the depth stays below 128
constexpr float kInf = std::numeric_limits<float>::infinity();

// One luminaire as the build sees it.
struct Prim {
  glm::vec3 lo, hi, centroid;
  glm::vec3 normal;          // unit; unused for spheres
  float intensity;           // luminance of the peak radiant intensity, W sr^-1
  float exponent;            // cos^m of the emission
  enum Kind : std::uint8_t { OneSided, TwoSided, Sphere } kind;
  std::uint32_t index;       // in the LightSet
};

// One cache line: a descent reads two sibling nodes per level, stored side by side.
struct alignas(64) Node {
  glm::vec3 centre;          // of the box of the luminaires' points
  float radius;              // of the box's bounding sphere, |half|
  glm::vec3 half;            // the box's half extent
  float intensity;           // luminance, W sr^-1: summed peak intensities
  glm::vec3 axis;            // unit axis of the normal cone
  float cos_spread;          // cosine of the cone's half angle: -1 is every direction
  float sin_spread;
  float exponent;            // the smallest cos^m exponent of the node's emission
  std::uint32_t index;       // interior: the first of its two children (the second follows);
                             // leaf: its first luminaire in order_
  std::uint16_t count;       // leaf: number of luminaires; 0 for interior nodes
  std::uint16_t two_sided;   // 1 if some luminaire emits from both sides
};
static_assert(sizeof(Node) == 64);

// cos(max(0, a - b)) from the cosines and sines of a and b, both in [0, pi].
inline float cos_sub_clamped(float cos_a, float sin_a, float cos_b, float sin_b) {
  return cos_a >= cos_b ? 1.0f : cos_a * cos_b + sin_a * sin_b;
}

// The orientation measure of a cone of half angle theta_o whose normals emit over the
// hemisphere (Conty Estevez & Kulla 2018, Eq. 1 with theta_e = pi / 2).
double orientation_measure(double theta_o) {
  constexpr double pi = 3.14159265358979323846;
  const double theta_w = std::min(theta_o + pi / 2, pi);
  return 2 * pi * (1 - std::cos(theta_o)) +
         pi / 2 * (2 * theta_w * std::sin(theta_o) - std::cos(theta_o - 2 * theta_w) -
                   2 * theta_o * std::sin(theta_o) + std::cos(theta_o));
}

double surface_area(const glm::vec3& lo, const glm::vec3& hi) {
  const glm::dvec3 d = glm::max(glm::dvec3(hi - lo), glm::dvec3(0.0));
  return 2 * (d.x * d.y + d.y * d.z + d.z * d.x);
}

// The bounds of prims[b, e) into node (all but the links).
void bound(const std::vector<Prim>& prims, std::size_t b, std::size_t e, Node& node) {
  glm::vec3 lo(kInf), hi(-kInf), sum(0.0f), reference(0.0f);
  double intensity = 0;
  float exponent = kInf;
  bool omni = false, two_sided = false;
  for (std::size_t k = b; k < e; ++k) {
    const Prim& p = prims[k];
    lo = glm::min(lo, p.lo);
    hi = glm::max(hi, p.hi);
    intensity += double(p.intensity);
    exponent = std::min(exponent, p.exponent);
    if (p.kind == Prim::Sphere) {
      omni = true;
      continue;
    }
    two_sided |= p.kind == Prim::TwoSided;
    if (reference == glm::vec3(0.0f)) reference = p.normal;
    // A two-sided normal counts on the side of the first normal (the cone is tested with |cos|).
    sum += p.kind == Prim::TwoSided && glm::dot(p.normal, reference) < 0 ? -p.normal : p.normal;
  }
  node.half = 0.5f * (hi - lo);
  node.centre = lo + node.half;
  node.radius = glm::length(node.half);
  node.intensity = static_cast<float>(std::min<double>(intensity, std::numeric_limits<float>::max()));
  node.exponent = exponent;
  node.two_sided = two_sided ? 1 : 0;
  const float length = glm::length(sum);
  node.axis = length > 1e-6f ? sum / length : glm::vec3(0, 0, 1);
  float cos_spread = 1.0f;
  if (omni) {
    cos_spread = -1.0f;
  } else {
    for (std::size_t k = b; k < e; ++k) {
      const float c = glm::dot(node.axis, prims[k].normal);
      cos_spread = std::min(cos_spread, prims[k].kind == Prim::TwoSided ? std::abs(c) : c);
    }
    // Rounding of the dot products must not leave a normal outside the cone.
    cos_spread = std::max(-1.0f, cos_spread - 1e-5f);
  }
  node.cos_spread = cos_spread;
  node.sin_spread = std::sqrt(std::max(0.0f, 1.0f - cos_spread * cos_spread));
}

// A bucket of the binned build.
struct Bin {
  glm::vec3 lo{kInf}, hi{-kInf}, normals{0.0f};
  double intensity = 0;
  int count = 0;
  bool omni = false;

  void add(const Prim& p) {
    lo = glm::min(lo, p.lo);
    hi = glm::max(hi, p.hi);
    intensity += double(p.intensity);
    ++count;
    omni |= p.kind != Prim::OneSided;
    normals += p.normal;
  }
  void add(const Bin& o) {
    lo = glm::min(lo, o.lo);
    hi = glm::max(hi, o.hi);
    intensity += o.intensity;
    count += o.count;
    omni |= o.omni;
    normals += o.normals;
  }
  // The surface-area-orientation cost, with the cone's spread guessed from how well the normals
  // agree (the exact cone is computed once the split is chosen).
  double cost() const {
    if (count == 0) return 0;
    constexpr double pi = 3.14159265358979323846;
    const double agreement = glm::length(normals) / count;  // 1: all alike
    const double theta_o = omni ? pi : std::acos(std::clamp(2 * agreement - 1, -1.0, 1.0));
    return intensity * orientation_measure(theta_o) * surface_area(lo, hi);
  }
};

class TreeSampler final : public LightSampler {
 public:
  TreeSampler(const LightSet& lights, const LightSamplerOptions& options)
      : lights_(&lights), options_(options), leaf_of_(lights.size(), kNone) {
    std::vector<Prim> prims;
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const LuminaireShape& l = lights[i];
      Prim p{};
      p.index = static_cast<std::uint32_t>(i);
      if (const auto* t = std::get_if<TriangleLuminaire>(&l)) {
        const glm::vec3 v1 = t->p0 + t->e1, v2 = t->p0 + t->e2;
        p.lo = glm::min(t->p0, glm::min(v1, v2));
        p.hi = glm::max(t->p0, glm::max(v1, v2));
        p.normal = t->normal;
        p.intensity = luminance(t->emission.radiance) * t->area;
        p.exponent = t->emission.exponent;
        p.kind = t->emission.two_sided ? Prim::TwoSided : Prim::OneSided;
      } else if (const auto* s = std::get_if<SphereLuminaire>(&l)) {
        p.lo = s->center - glm::vec3(s->radius);
        p.hi = s->center + glm::vec3(s->radius);
        p.normal = glm::vec3(0.0f);
        p.intensity = luminance(s->emission.radiance) * kPi * s->radius * s->radius;
        p.exponent = 0.0f;  // seen from anywhere, the sphere's intensity is at most Le pi r^2
        p.kind = Prim::Sphere;
      } else {
        if (!options.exclude_sun) sun_ = static_cast<std::ptrdiff_t>(i);
        continue;
      }
      if (!std::isfinite(p.intensity)) p.intensity = std::numeric_limits<float>::max();
      p.centroid = 0.5f * (p.lo + p.hi);
      prims.push_back(p);
    }
    if (!prims.empty()) {
      nodes_.reserve(2 * prims.size() / std::max(1, options.tree_leaf_size) + 1);
      nodes_.emplace_back();
      parent_.push_back(kNone);
      build(prims, 0, prims.size(), 0, 0);
      order_.resize(prims.size());
      for (std::size_t k = 0; k < prims.size(); ++k) order_[k] = prims[k].index;
    }
  }

  std::optional<SampledLight> sample(const LightSampleContext& ctx, float u_in) const override {
    const Shading sh(ctx);
    double u = u_in;
    const auto [root, p_sun] = top(ctx, sh);
    if (u < p_sun) return SampledLight{static_cast<std::uint32_t>(sun_), static_cast<float>(p_sun)};
    if (root < 0 || p_sun >= 1.0) return std::nullopt;
    u = std::min((u - p_sun) / (1.0 - p_sun), kOneBelow);
    double p = 1.0 - p_sun;
    std::uint32_t n = 0;
    while (nodes_[n].count == 0) {
      const double left = split(n, ctx, sh);
      if (u < left) {
        u = std::min(u / left, kOneBelow);
        p *= left;
        n = nodes_[n].index;
      } else {
        u = std::min((u - left) / (1.0 - left), kOneBelow);
        p *= 1.0 - left;
        n = nodes_[n].index + 1;
      }
    }
    std::array<double, kMaxTreeLeafSize> alpha;
    const Node& leaf = nodes_[n];
    cluster(leaf, ctx, alpha);
    double cdf = 0;
    std::uint32_t chosen = leaf.count;
    for (std::uint32_t j = 0; j < leaf.count; ++j) {
      if (alpha[j] <= 0) continue;
      chosen = j;  // the last with a share: rounding of the sum cannot leave u past the end
      if (u < (cdf += alpha[j])) break;
    }
    if (chosen == leaf.count) return std::nullopt;
    p *= alpha[chosen];
    if (!(p > 0)) return std::nullopt;
    return SampledLight{order_[leaf.index + chosen], static_cast<float>(p)};
  }

  float pmf(const LightSampleContext& ctx, std::size_t i) const override {
    const Shading sh(ctx);
    const auto [root, p_sun] = top(ctx, sh);
    if (static_cast<std::ptrdiff_t>(i) == sun_) return static_cast<float>(p_sun);
    const std::uint32_t n = leaf_of_[i];
    if (n == kNone || root < 0 || p_sun >= 1.0) return 0.0f;
    // The path's choices, multiplied root first as sample() does (the same rounding).
    std::array<double, 128> path;
    int depth = 0;
    for (std::uint32_t c = n; c != 0; c = parent_[c]) {
      const std::uint32_t parent = parent_[c];
      const double left = split(parent, ctx, sh);
      path[depth++] = c == nodes_[parent].index ? left : 1.0 - left;
    }
    double p = 1.0 - p_sun;
    while (depth > 0) p *= path[--depth];
    std::array<double, kMaxTreeLeafSize> alpha;
    const Node& leaf = nodes_[n];
    cluster(leaf, ctx, alpha);
    for (std::uint32_t j = 0; j < leaf.count; ++j)
      if (order_[leaf.index + j] == i) return static_cast<float>(p * alpha[j]);
    return 0.0f;
  }

 private:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  static constexpr double kOneBelow = 1.0 - 0x1p-53;

  // What the lobe bound needs of the shading point, computed once per call.
  struct Shading {
    float diffuse = 1.0f;   // luminance of albedo / pi, or 1 without a material
    float specular = 0.0f;  // luminance of the Phong peak (m + 2) / (2 pi) ks; 0: no lobe
    float exponent = 0.0f;
    glm::vec3 mirror{0.0f};  // wo mirrored about n
    explicit Shading(const LightSampleContext& ctx) {
      if (!ctx.material) return;
      diffuse = luminance(ctx.material->albedo) / kPi;
      if (ctx.material->specular == glm::vec3(0.0f) || ctx.wo == glm::vec3(0.0f)) return;
      exponent = ctx.material->exponent;
      specular = luminance(ctx.material->specular) * (exponent + 2.0f) / (2.0f * kPi);
      mirror = 2.0f * glm::dot(ctx.wo, ctx.n) * ctx.n - ctx.wo;
    }
    // A bound of the BRDF over the directions within the angle (cos_b, sin_b) of unit wi.
    float bound(const glm::vec3& wi, float cos_b, float sin_b) const {
      if (specular <= 0.0f) return diffuse;
      const float c = glm::dot(mirror, wi);
      const float s = std::sqrt(std::max(0.0f, 1.0f - c * c));
      const float cr = std::max(0.0f, cos_sub_clamped(c, s, cos_b, sin_b));
      return diffuse + specular * (exponent == 0.0f ? 1.0f : std::pow(cr, exponent));
    }
  };

  // The node's importance at ctx, >= 0, or -1 where its bounds prove that none of its
  // luminaires can contribute.
  static float importance(const Node& node, const LightSampleContext& ctx, const Shading& sh) {
    const glm::vec3 d = node.centre - ctx.p;
    const float d2 = glm::dot(d, d), radius = node.radius, r2 = radius * radius;
    // Receiver: the highest point of the box over the tangent plane (exact for a box). The margin
    // keeps rounding from ever refusing what can_contribute() would accept.
    const float highest = glm::dot(d, ctx.n) + glm::dot(node.half, glm::abs(ctx.n));
    if (highest < -1e-5f * (std::abs(d.x) + std::abs(d.y) + std::abs(d.z) + radius)) return -1.0f;
    if (d2 <= r2)  // x inside the node's bounding sphere: no angle bounds
      return bounded(node.intensity * sh.bound(ctx.n, -1.0f, 0.0f) / std::max(d2, r2));
    // Angles as (cos, sin) pairs, the sines taken only where a bound needs them: theta_b bounds
    // the node as seen from x.
    const float inv_distance = 1.0f / std::sqrt(d2);
    const float sin_b = radius * inv_distance, cos_b = std::sqrt(1.0f - sin_b * sin_b);
    const glm::vec3 wi = d * inv_distance;
    // Emitter: the smallest angle between a normal of the cone and a direction from the node to
    // x, theta' = max(0, theta_w - theta_o - theta_b).
    float cos_w = -glm::dot(node.axis, wi);
    if (node.two_sided) cos_w = std::abs(cos_w);
    float cos_e = 1.0f;
    if (cos_w < node.cos_spread) {
      const float sin_w = std::sqrt(std::max(0.0f, 1.0f - cos_w * cos_w));
      const float cos_x = cos_w * node.cos_spread + sin_w * node.sin_spread;
      if (cos_x < cos_b) {
        const float sin_x = sin_w * node.cos_spread - cos_w * node.sin_spread;
        cos_e = cos_x * cos_b + sin_x * sin_b;
        if (cos_e < -1e-4f) return -1.0f;  // every normal faces away from x
      }
    }
    const float emit = std::max(0.0f, cos_e);
    const float falloff = node.exponent == 0.0f ? emit : std::pow(emit, node.exponent + 1.0f);
    // Receiver cosine at the most favourable direction of the node.
    const float cos_i = glm::dot(ctx.n, wi);
    float receive = 1.0f;
    if (cos_i < cos_b) {
      const float sin_i = std::sqrt(std::max(0.0f, 1.0f - cos_i * cos_i));
      receive = std::max(0.0f, cos_i * cos_b + sin_i * sin_b);
    }
    return bounded(node.intensity * falloff * receive * sh.bound(wi, cos_b, sin_b) / d2);
  }
  static float bounded(float v) {
    return std::isfinite(v) ? std::max(v, 0.0f) : std::numeric_limits<float>::max();
  }

  // The probability of the first of two choices of importances a and b (-1: impossible).
  static double choose(float a, float b) {
    if (a < 0 && b < 0) return 0.5;  // mass that reached here still needs a place to go
    if (a < 0) return 0.0;
    if (b < 0) return 1.0;
    const double total = double(a) + double(b);
    if (!(total > 0)) return 0.5;
    return kDescentFloor / 2 + (1.0 - kDescentFloor) * (double(a) / total);
  }
  double split(std::uint32_t n, const LightSampleContext& ctx, const Shading& sh) const {
    const Node* children = &nodes_[nodes_[n].index];
    return choose(importance(children[0], ctx, sh), importance(children[1], ctx, sh));
  }

  // The root's importance (-1: no luminaire of the tree can contribute) and the sun's share.
  std::pair<float, double> top(const LightSampleContext& ctx, const Shading& sh) const {
    const float root = nodes_.empty() ? -1.0f : importance(nodes_[0], ctx, sh);
    return {root, sun_share(ctx, sh, root)};
  }

  // The sun's share of the union (0 without a sun in it): its irradiance at the receiver's best
  // cosine against the tree's root, of importance `tree`.
  double sun_share(const LightSampleContext& ctx, const Shading& sh, float tree) const {
    if (sun_ < 0) return 0.0;
    const auto i = static_cast<std::size_t>(sun_);
    if (!lights_->can_contribute(i, ctx.p, ctx.n)) return 0.0;
    const auto& sun = std::get<SunLuminaire>((*lights_)[i]);
    const float cos_h = sun.cos_half_angle;
    const float sin_h = std::sqrt(std::max(0.0f, sun.one_minus_cos * (2.0f - sun.one_minus_cos)));
    const float c = glm::dot(ctx.n, sun.direction);
    const float s = std::sqrt(std::max(0.0f, 1.0f - c * c));
    const float receive = std::max(0.0f, cos_sub_clamped(c, s, cos_h, sin_h));
    const float value = bounded(luminance(sun.irradiance) * receive * sh.bound(sun.direction, cos_h, sin_h));
    return choose(value, tree);
  }

  void cluster(const Node& leaf, const LightSampleContext& ctx,
               std::array<double, kMaxTreeLeafSize>& alpha) const {
    // A cluster of one takes all that reaches it (the guard's rule, with nothing to estimate).
    if (leaf.count == 1 && options_.false_zero_guard) {
      alpha[0] = 1.0;
      return;
    }
    guarded_alphas(*lights_, options_, ctx,
                   std::span<const std::uint32_t>(order_.data() + leaf.index, leaf.count),
                   std::span<double>(alpha.data(), leaf.count), /*uniform_if_none=*/true);
  }

  // Fills the node at `index` (already allocated) with prims[b, e) and, if they are more than a
  // cluster, allocates its two children side by side and builds them.
  void build(std::vector<Prim>& prims, std::size_t b, std::size_t e, std::uint32_t index,
             int depth) {
    Node node{};
    bound(prims, b, e, node);
    const std::size_t n = e - b;
    if (n <= static_cast<std::size_t>(options_.tree_leaf_size)) {
      node.index = static_cast<std::uint32_t>(b);
      node.count = static_cast<std::uint16_t>(n);
      for (std::size_t k = b; k < e; ++k) leaf_of_[prims[k].index] = index;
      nodes_[index] = node;
      return;
    }
    const std::size_t mid = partition(prims, b, e, node, depth);
    const auto children = static_cast<std::uint32_t>(nodes_.size());
    node.index = children;
    nodes_[index] = node;
    nodes_.resize(nodes_.size() + 2);
    parent_.resize(nodes_.size(), index);
    build(prims, b, mid, children, depth + 1);
    build(prims, mid, e, children + 1, depth + 1);
  }

  // Splits prims[b, e) where the binned surface-area-orientation cost is least; returns the
  // first index of the second part (strictly inside the range).
  static std::size_t partition(std::vector<Prim>& prims, std::size_t b, std::size_t e,
                               const Node& node, int depth) {
    glm::vec3 lo(kInf), hi(-kInf);
    for (std::size_t k = b; k < e; ++k) {
      lo = glm::min(lo, prims[k].centroid);
      hi = glm::max(hi, prims[k].centroid);
    }
    const glm::vec3 extent = hi - lo, box = 2.0f * node.half;
    const float widest = std::max(box.x, std::max(box.y, box.z));
    int best_axis = -1, best_split = 0;
    double best_cost = std::numeric_limits<double>::infinity();
    for (int axis = 0; axis < 3 && depth < kMaxSahDepth; ++axis) {
      if (!(extent[axis] > 0.0f)) continue;
      std::array<Bin, kBins> bins;
      const float scale = kBins / extent[axis];
      for (std::size_t k = b; k < e; ++k)
        bins[bin_of(prims[k].centroid[axis], lo[axis], scale)].add(prims[k]);
      // Costs of the splits after bin s, from both ends; a thin box is penalized by its
      // widest extent over this axis's (so that splits do not make slivers).
      std::array<double, kBins - 1> below{};
      Bin acc;
      for (int s = 0; s < kBins - 1; ++s) acc.add(bins[s]), below[s] = acc.cost();
      acc = Bin{};
      const double thin = box[axis] > 0.0f ? double(widest / box[axis]) : 1.0;
      for (int s = kBins - 1; s > 0; --s) {
        acc.add(bins[s]);
        const double cost = (below[s - 1] + acc.cost()) * thin;
        if (cost < best_cost) best_cost = cost, best_axis = axis, best_split = s;
      }
    }
    if (best_axis >= 0) {
      const float scale = kBins / extent[best_axis];
      const auto middle = std::partition(prims.begin() + b, prims.begin() + e, [&](const Prim& p) {
        return bin_of(p.centroid[best_axis], lo[best_axis], scale) < best_split;
      });
      const auto mid = static_cast<std::size_t>(middle - prims.begin());
      if (mid > b && mid < e) return mid;
    }
    // No useful split (every centroid alike, or too deep): halves along the widest extent.
    const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
    const std::size_t mid = b + (e - b) / 2;
    std::nth_element(prims.begin() + b, prims.begin() + mid, prims.begin() + e,
                     [axis](const Prim& p, const Prim& q) {
                       return p.centroid[axis] < q.centroid[axis] ||
                              (p.centroid[axis] == q.centroid[axis] && p.index < q.index);
                     });
    return mid;
  }
  static int bin_of(float x, float lo, float scale) {
    return std::clamp(static_cast<int>((x - lo) * scale), 0, kBins - 1);
  }

  const LightSet* lights_;
  LightSamplerOptions options_;
  std::vector<Node> nodes_;               // nodes_[0] is the root
  std::vector<std::uint32_t> parent_;     // per node (pmf's walk up); kNone for the root
  std::vector<std::uint32_t> order_;      // luminaire indices, leaf by leaf
  std::vector<std::uint32_t> leaf_of_;    // per luminaire: its leaf, kNone for the sun
  std::ptrdiff_t sun_ = -1;               // the sun, if in the union
};

}  // namespace

std::unique_ptr<LightSampler> create_tree_sampler(const LightSet& lights,
                                                  const LightSamplerOptions& options) {
  if (options.tree_leaf_size < 1 || options.tree_leaf_size > kMaxTreeLeafSize)
    throw Error("tree leaf size " + std::to_string(options.tree_leaf_size) +
                " is outside [1, " + std::to_string(kMaxTreeLeafSize) + "]");
  return std::make_unique<TreeSampler>(lights, options);
}

}  // namespace dl::detail
