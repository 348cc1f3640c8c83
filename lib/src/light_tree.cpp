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
// surface-area-orientation cost, O(N log N), its top levels in parallel on the caller's arena's
// threads (the same tree on any number), into a binary tree that is then collapsed into a wide
// one: 4 children per node at the two top levels (the visibility hook's lanes), 8 below. A
// descent evaluates a node's children at once in SIMD lanes (tree_importance.h: 8 lanes in one
// AVX2 instruction where the CPU has it, the same floats in two SSE ones where not), and there
// are about a third as many levels as in the binary tree. Against the 4-wide tree of before, on
// manylights: 0.78x the levels, 0.72x the tree's instructions, 0.88x the variance (fewer levels
// to lose the descent floor's mass over, and a choice among eight tighter bounds at once).
//
// The false-zero rule: a node's importance is "impossible" only where its bounds prove that none
// of its luminaires can contribute (the whole box behind the tangent plane, or every normal of
// the cone facing away from x); every other child keeps at least kDescentFloorF / m of its
// parent's probability (m: the node's children that can contribute), so every luminaire that can
// contribute has pmf > 0.
//
// `fitted` with a visibility grid (visibility_grid.h) is this tree with one hook: the importances
// of the two top levels' lanes (and the sun's) are multiplied by the shading point's cell's
// exp(w), looked up once per call; the descent floor keeps the false-zero rule for any weights.

#include <directlight/error.h>
#include <directlight/visibility_grid.h>

#include "cpu_kernels.h"
#include "light_estimates.h"
#include "lanes.h"
#include "light_tree.h"
#include "tree_importance.h"
#include "sampling_math.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

namespace dl::detail {
namespace {

constexpr int kBins = 12;
constexpr int kMaxSahDepth = 48;  // below it, median splits: the depth stays below 128
// The build's parallel top splits ranges of more luminaires than this; a smaller range is one
// task's (milliseconds of work: far more than a task's overhead).
constexpr std::size_t kSerialPrims = 4096;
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

// A node of the binary tree the build makes (then collapsed into WideNodes, which the descent
// reads).
struct Node {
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

// The build adds and bounds prims' vectors in SIMD lanes: x, y, z and a fourth that is never
// read (the prim's next float). The lanes' operations are glm's, so the results are the same.
static_assert(offsetof(Prim, normal) + sizeof(f4) <= sizeof(Prim), "a vector's fourth lane is the prim's");
f4 lanes(const Prim& p, std::size_t offset) {
  f4 v;
  std::memcpy(&v, reinterpret_cast<const unsigned char*>(&p) + offset, sizeof v);
  return v;
}
glm::vec3 xyz(f4 v) { return {v[0], v[1], v[2]}; }
f4 min_of(f4 x, f4 y) { return y < x ? y : x; }  // glm::min, lane-wise
f4 max_of(f4 x, f4 y) { return x < y ? y : x; }  // glm::max
constexpr f4 kInf4{kInf, kInf, kInf, kInf};

// A box: of the luminaires' points, or of their centroids.
struct Box {
  glm::vec3 lo{kInf}, hi{-kInf};
};

// The bounds of prims[b, e) into node (all but the links); returns the box of their centroids,
// which partition() bins (one pass over the prims for both).
Box bound(const std::vector<Prim>& prims, std::size_t b, std::size_t e, Node& node) {
  f4 lo = kInf4, hi = -kInf4, centroid_lo = kInf4, centroid_hi = -kInf4, sum{};
  glm::vec3 reference(0.0f);
  double intensity = 0;
  float exponent = kInf;
  bool omni = false, two_sided = false;
  for (std::size_t k = b; k < e; ++k) {
    const Prim& p = prims[k];
    lo = min_of(lo, lanes(p, offsetof(Prim, lo)));
    hi = max_of(hi, lanes(p, offsetof(Prim, hi)));
    const f4 centroid = lanes(p, offsetof(Prim, centroid));
    centroid_lo = min_of(centroid_lo, centroid);
    centroid_hi = max_of(centroid_hi, centroid);
    intensity += double(p.intensity);
    exponent = std::min(exponent, p.exponent);
    if (p.kind == Prim::Sphere) {
      omni = true;
      continue;
    }
    two_sided |= p.kind == Prim::TwoSided;
    if (reference == glm::vec3(0.0f)) reference = p.normal;
    // A two-sided normal counts on the side of the first normal (the cone is tested with |cos|).
    const f4 normal = lanes(p, offsetof(Prim, normal));
    sum += p.kind == Prim::TwoSided && glm::dot(p.normal, reference) < 0 ? -normal : normal;
  }
  node.half = 0.5f * (xyz(hi) - xyz(lo));
  node.centre = xyz(lo) + node.half;
  node.radius = glm::length(node.half);
  node.intensity = static_cast<float>(std::min<double>(intensity, std::numeric_limits<float>::max()));
  node.exponent = exponent;
  node.two_sided = two_sided ? 1 : 0;
  const float length = glm::length(xyz(sum));
  node.axis = length > 1e-6f ? xyz(sum) / length : glm::vec3(0, 0, 1);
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
  return Box{xyz(centroid_lo), xyz(centroid_hi)};
}

// A bucket of the binned build.
struct Bin {
  f4 lo = kInf4, hi = -kInf4, normals{};
  double intensity = 0;
  int count = 0;
  bool omni = false;

  void add(const Prim& p) {
    lo = min_of(lo, lanes(p, offsetof(Prim, lo)));
    hi = max_of(hi, lanes(p, offsetof(Prim, hi)));
    intensity += double(p.intensity);
    ++count;
    omni |= p.kind != Prim::OneSided;
    normals += lanes(p, offsetof(Prim, normal));
  }
  void add(const Bin& o) {
    lo = min_of(lo, o.lo);
    hi = max_of(hi, o.hi);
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
    const double agreement = glm::length(xyz(normals)) / count;  // 1: all alike
    const double theta_o = omni ? pi : std::acos(std::clamp(2 * agreement - 1, -1.0, 1.0));
    return intensity * orientation_measure(theta_o) * surface_area(xyz(lo), xyz(hi));
  }
};

class TreeSampler final : public LightSampler {
 public:
  TreeSampler(const LightSet& lights, const LightSamplerOptions& options)
      : lights_(&lights), options_(options), leaf_of_(lights.size(), Slot{kNone, 0}) {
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
      binary_.reserve(node_count(prims.size()));
      binary_.emplace_back();
      // On one thread (the caller's arena's concurrency: dlrender's --threads), the serial
      // build; else the parallel top, which lays out the same nodes.
      if (prims.size() > kSerialPrims && tbb::this_task_arena::max_concurrency() > 1)
        splice(*split(prims, 0, prims.size(), 0), 0);
      else
        build(binary_, prims, 0, prims.size(), 0, 0);
      order_.resize(prims.size());
      for (std::size_t k = 0; k < prims.size(); ++k) order_[k] = prims[k].index;
      wide_.reserve(binary_.size() / 2 + 1);
      wide_.emplace_back();
      up_.push_back(Slot{kNone, 0});
      collapse(0, 0, 0);
      binary_ = {};
      number_lanes();
    }
    if (lane_of_.empty()) lane_of_.assign(lights.size(), -1);  // no triangle or sphere: the sun alone
    if (options.strategy == AlphaStrategy::Fitted && options.model.visibility) set_grid(*options.model.visibility);
  }

  std::optional<SampledLight> sample(const LightSampleContext& ctx, float u) const override {
    Walk k(ctx);
    start(k, u);
    while (!k.done) {
      descend(k);
      if (!k.done) load(k);
    }
    return k.result;
  }

  // Four descents at a time, level by level: a descent is a chain of dependent levels (each
  // level's choice names the next node), and four independent chains keep the core busy where
  // one waits. One thread, against one descent after another: manylights 0.81x the time,
  // sunroom 0.90x (bench/README.md); eight at a time were no faster (0.98-0.99x of four).
  void sample_points(std::span<const LightSampleContext> ctx, std::span<const float> u,
                     std::span<SampledLight> out) const override {
    for (std::size_t j0 = 0; j0 < ctx.size(); j0 += kWidth) {
      const std::size_t m = std::min<std::size_t>(kWidth, ctx.size() - j0);
      const auto at = [&](std::size_t k) { return j0 + std::min(k, m - 1); };  // a short group: unused walks
      Walk walk[kWidth] = {Walk(ctx[at(0)]), Walk(ctx[at(1)]), Walk(ctx[at(2)]), Walk(ctx[at(3)])};
      for (std::size_t k = 0; k < m; ++k) start(walk[k], u[j0 + k]);  // a short group's rest idle
      for (bool busy = true; busy;) {
        busy = false;
        for (std::size_t k = 0; k < m; ++k)
          if (!walk[k].done) descend(walk[k]);
        for (std::size_t k = 0; k < m; ++k)
          if (!walk[k].done) {
            load(walk[k]);
            busy = true;
          }
      }
      for (std::size_t k = 0; k < m; ++k) out[j0 + k] = walk[k].result.value_or(SampledLight{});
    }
  }

  float pmf(const LightSampleContext& ctx, std::size_t i) const override {
    const Shading sh(ctx);
    const float* f = factors(ctx);
    f8 root;
    const Top top = this->top(ctx, sh, f, root);
    if (static_cast<std::ptrdiff_t>(i) == sun_) return static_cast<float>(top.p_sun);
    const Slot leaf = leaf_of_[i];
    if (leaf.node == kNone || !top.tree_can_contribute || top.p_sun >= 1.0) return 0.0f;
    // The path's choices, multiplied root first as sample() does (the same rounding).
    std::array<double, 128> path;
    int depth = 0;
    for (Slot s = leaf; s.node != kNone; s = up_[s.node]) {
      const WideNode& node = wide_[s.node];
      f8 v;
      if (s.node != 0) {
        importance(node, sh, v);
        weigh(v, node, f);
      }
      path[depth++] = double(share(s.node == 0 ? root : v, node.width, int(s.slot)));
    }
    double p = 1.0 - top.p_sun;
    while (depth > 0) p *= path[--depth];
    const std::span<const std::uint32_t> cluster = members(wide_[leaf.node], int(leaf.slot));
    std::array<double, kMaxTreeLeafSize> alpha;
    alphas(cluster, ctx, alpha);
    for (std::size_t j = 0; j < cluster.size(); ++j)
      if (cluster[j] == i) return static_cast<float>(p * alpha[j]);
    return 0.0f;
  }

  // --- What a visibility fit needs (tree_visibility_terms, light_tree.h) ---
  const std::vector<std::int32_t>& lane_parent() const { return lane_parent_; }
  const std::vector<std::int32_t>& lane_of() const { return lane_of_; }
  // The sun's unweighted value, then every weighted lane's unweighted importance, at ctx.
  void terms(const LightSampleContext& ctx, std::span<float> out) const {
    const Shading sh(ctx);
    out[0] = sun_value(ctx, sh);
    std::fill(out.begin() + 1, out.end(), -1.0f);
    for (std::uint32_t w = 0; w < wide_.size(); ++w) {
      const WideNode& node = wide_[w];
      if (node.weights < 0) continue;
      f8 v;
      importance(node, sh, v);
      for (int k = 0; k < node.width; ++k) out[1 + static_cast<std::size_t>(node.weights + k)] = v[k];
    }
  }

 private:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  static constexpr double kOneBelow = 1.0 - 0x1p-53;

  // Where a wide node or a cluster hangs: its parent wide node and the lane in it.
  struct Slot {
    std::uint32_t node;
    std::uint32_t slot;
  };

  // What the importance needs of the shading point, computed once per call.
  struct Shading {
    ImportancePoint point;  // what the kernel reads; its diffuse: the bound's (bsdf.h), or 1
    float specular = 0.0f;  // the lobe's peak; 0: no lobe
    float exponent = 0.0f;
    glm::vec3 mirror{0.0f};  // wo mirrored about n
    explicit Shading(const LightSampleContext& ctx) {
      point.px = ctx.p.x, point.py = ctx.p.y, point.pz = ctx.p.z;
      point.nx = ctx.n.x, point.ny = ctx.n.y, point.nz = ctx.n.z;
      const std::optional<ReflectionBound> b = ctx.bsdf ? ctx.bsdf->bound() : std::nullopt;
      if (!b) return;
      point.diffuse = point.peak = b->diffuse;
      if (b->specular <= 0.0f || ctx.wo == glm::vec3(0.0f)) return;
      exponent = b->exponent;
      specular = b->specular;
      point.peak = b->diffuse + specular;
      mirror = 2.0f * glm::dot(ctx.wo, ctx.n) * ctx.n - ctx.wo;
    }
    // A bound of the BRDF over the directions within the angle (cos_b, sin_b) of unit wi.
    float bound(const glm::vec3& wi, float cos_b, float sin_b) const {
      const float diffuse = point.diffuse;
      if (specular <= 0.0f) return diffuse;
      const float c = glm::dot(mirror, wi);
      const float s = std::sqrt(std::max(0.0f, 1.0f - c * c));
      const float cr = std::max(0.0f, cos_sub_clamped(c, s, cos_b, sin_b));
      return diffuse + specular * (exponent == 0.0f ? 1.0f : std::pow(cr, exponent));
    }
  };


  // The importances at ctx of the node's children, lane by lane: >= 0, or -1 where the child's
  // bounds prove that none of its luminaires can contribute (tree_importance.h); lanes past
  // node.width are garbage. The kernel finishes the common case (no cos^m emission, no lobe);
  // the rest is finished here, lane by lane.
  void importance(const WideNode& node, const Shading& sh, f8& out) const {
    if (!node.any_exponent && sh.specular <= 0.0f) {
      kernel_.importance(node, sh.point, out, nullptr);
      return;
    }
    ImportanceParts q;
    kernel_.importance(node, sh.point, out, &q);
    if (node.any_exponent)
      for (int k = 0; k < node.width; ++k)
        if (node.exponent[k] != 0.0f) q.falloff[k] = std::pow(q.falloff[k], node.exponent[k] + 1.0f);
    f8 lobe = splat8(sh.point.diffuse);
    if (sh.specular > 0.0f)
      for (int k = 0; k < node.width; ++k)
        lobe[k] = sh.bound(glm::vec3(q.dx[k], q.dy[k], q.dz[k]) * q.inv_distance[k], q.cos_b[k], q.sin_b[k]);
    kernel_.finish(node, q, lobe, out);
  }
  static float bounded(float v) {
    return std::isfinite(v) ? std::max(v, 0.0f) : std::numeric_limits<float>::max();
  }

  // The choice among the first `width` lanes of the given importances (tree_importance.h).
  float share(const f8& importances, int width, int k) const {
    LaneWeights c;
    kernel_.weights(importances, width, c);
    return std::min(1.0f, c.w[k] / c.total);  // a lone lane's: 1 + ulp
  }

  // Whether any of the root's children can contribute, and the sun's share; their importances
  // into root.
  struct Top {
    bool tree_can_contribute = false;
    double p_sun = 0;
  };
  Top top(const LightSampleContext& ctx, const Shading& sh, const float* f, f8& root) const {
    Top t;
    float tree = -1.0f;  // the tree's importance for the sun's share: its children's sum
    if (!wide_.empty()) {
      importance(wide_[0], sh, root);
      weigh(root, wide_[0], f);
      float sum = 0.0f;
      for (int k = 0; k < wide_[0].width; ++k)
        if (root[k] >= 0.0f) sum += root[k], tree = sum;
      t.tree_can_contribute = tree >= 0;
    }
    float sun = sun_value(ctx, sh);
    if (f && sun >= 0.0f) sun = std::min(sun * f[lane_parent_.size()], std::numeric_limits<float>::max());
    if (sun >= 0.0f) {
      const f8 both{sun, tree < 0 ? tree : bounded(tree), -1.0f, -1.0f, -1.0f, -1.0f, -1.0f, -1.0f};
      t.p_sun = double(share(both, 2, 0));
    }
    return t;
  }

  // The sun's value against the tree's importance at the root: its irradiance at the receiver's
  // best cosine; -1 without a sun in the union, or where it cannot contribute.
  float sun_value(const LightSampleContext& ctx, const Shading& sh) const {
    if (sun_ < 0) return -1.0f;
    const auto i = static_cast<std::size_t>(sun_);
    if (!lights_->can_contribute(i, ctx.p, ctx.n)) return -1.0f;
    const auto& sun = std::get<SunLuminaire>((*lights_)[i]);
    const float cos_h = sun.cos_half_angle;
    const float sin_h = std::sqrt(std::max(0.0f, sun.one_minus_cos * (2.0f - sun.one_minus_cos)));
    const float c = glm::dot(ctx.n, sun.direction);
    const float s = std::sqrt(std::max(0.0f, 1.0f - c * c));
    const float receive = std::max(0.0f, cos_sub_clamped(c, s, cos_h, sin_h));
    return bounded(luminance(sun.irradiance) * receive * sh.bound(sun.direction, cos_h, sin_h));
  }

  // One descent of sample(): start() takes the top's choice (the sun, nothing, or the root),
  // descend() and load() one level; `result` is set once `done`.
  struct Walk {
    explicit Walk(const LightSampleContext& c) : ctx(&c), sh(c) {}
    const LightSampleContext* ctx;
    Shading sh;
    const float* f = nullptr;
    double a = 0, width = 0, p = 0;
    std::uint32_t w = 0;
    f8 importances{};
    bool done = false;
    std::optional<SampledLight> result;
  };
  void start(Walk& k, float u_in) const {
    const double u = static_cast<double>(u_in);
    k.f = factors(*k.ctx);
    const Top top = this->top(*k.ctx, k.sh, k.f, k.importances);
    if (u < top.p_sun) {
      k.result = SampledLight{static_cast<std::uint32_t>(sun_), static_cast<float>(top.p_sun)};
      k.done = true;
      return;
    }
    if (!top.tree_can_contribute || top.p_sun >= 1.0) {
      k.done = true;
      return;
    }
    // The descent narrows [lo, lo + width) around u, a = u - lo: a child's part of it starts at
    // lo + width x (its siblings' shares before it). Kept as a and width in double, so that u
    // keeps its digits over any depth, and rescaled into the chosen part once, for the cluster.
    // The path's probability p is the product of the shares, as pmf() takes it; width is the
    // same up to rounding, but computed as r w[k], r = width / total. The descent is as fast as
    // the chain from one level's importances to the next node, so the choice itself compares
    // a total with width cdf (multiplications): the division is needed only by the next level's
    // a and width, and is done while the next node's importances are computed.
    k.a = u - top.p_sun;
    k.width = 1.0 - top.p_sun;
    k.p = k.width;
    k.w = 0;
  }
  // A level of the descent in two steps, so that the next node's load is not waited for:
  // descend() chooses the lane and prefetches what it names (the next node, or the chosen
  // luminaire), load() computes the next node's importances. sample_points() runs the other
  // walks' steps between the two; at 65,536 luminaires (a tree of 5.4 MB) the loads of the
  // nodes and of the luminaire were half of the tree's time.
  [[gnu::always_inline]] void descend(Walk& k) const {
    const WideNode& node = wide_[k.w];
    // The kernel's choice compares a total with width cdf (multiplications): the division is
    // needed only by the next level's a and width.
    LaneChoice c;
    kernel_.choose(k.importances, node.width, k.a, k.width, c);
    const int j = c.lane;
    const double r = k.width / double(c.total);
    k.a -= r * double(c.before);
    k.width = r * double(c.weight);
    k.p *= double(std::min(1.0f, c.weight / c.total));
    if (node.count[j] > 0) {
      k.result = from_cluster(members(node, j), *k.ctx, std::clamp(k.a / k.width, 0.0, kOneBelow), k.p);
      if (k.result) lights_->prefetch(k.result->index);
      k.done = true;
      return;
    }
    k.w = node.child[j];
    const char* next = reinterpret_cast<const char*>(&wide_[k.w]);
    for (std::size_t line = 0; line < sizeof(WideNode); line += 64) __builtin_prefetch(next + line);
  }
  [[gnu::always_inline]] void load(Walk& k) const {
    importance(wide_[k.w], k.sh, k.importances);
    weigh(k.importances, wide_[k.w], k.f);
  }

  // --- The visibility hook ---
  // The grid's exp(w) row of ctx's cell, or null without a grid.
  const float* factors(const LightSampleContext& ctx) const {
    if (factor_.empty()) return nullptr;
    return factor_.data() + VisibilityGrid::cell(ctx.p, grid_lo_, grid_scale_, grid_cells_) * factor_stride_;
  }
  // The importances of a node's lanes times their weights (impossible lanes stay -1).
  static void weigh(f8& v, const WideNode& node, const float* f) {
    if (!f || node.weights < 0) return;
    for (int k = 0; k < node.width; ++k)
      if (v[k] >= 0.0f) v[k] = std::min(v[k] * f[node.weights + k], std::numeric_limits<float>::max());
  }
  // Numbers the root's lanes, then those of each of its interior children, and finds each
  // luminaire's deepest weighted lane.
  void number_lanes() {
    const WideNode& root = wide_[0];
    wide_[0].weights = 0;
    for (int k = 0; k < root.width; ++k) lane_parent_.push_back(-1);
    for (int k = 0; k < root.width; ++k) {
      if (root.count[k] > 0) continue;
      WideNode& child = wide_[root.child[k]];
      child.weights = static_cast<std::int16_t>(lane_parent_.size());
      for (int j = 0; j < child.width; ++j) lane_parent_.push_back(k);
    }
    lane_of_.assign(lights_->size(), -1);
    for (int k = 0; k < root.width; ++k) {
      if (root.count[k] > 0) {
        mark(members(root, k), k);
        continue;
      }
      const WideNode& child = wide_[root.child[k]];
      for (int j = 0; j < child.width; ++j) mark_lane(child, j, child.weights + j);
    }
  }
  void mark(std::span<const std::uint32_t> cluster, int lane) {
    for (const std::uint32_t i : cluster) lane_of_[i] = lane;
  }
  void mark_lane(const WideNode& node, int k, int lane) {
    if (node.count[k] > 0) return mark(members(node, k), lane);
    const WideNode& child = wide_[node.child[k]];
    for (int j = 0; j < child.width; ++j) mark_lane(child, j, lane);
  }
  void set_grid(const VisibilityGrid& grid) {
    const std::string at = (grid.source.empty() ? std::string() : grid.source + ": ") + "visibility: ";
    if (grid.lanes != static_cast<int>(lane_parent_.size()))
      throw Error(at + "the grid has " + std::to_string(grid.lanes) + " lanes, this scene's light tree " +
                  std::to_string(lane_parent_.size()) + " (fitted to another scene or tree)");
    if (grid.log_weight.size() != grid.cell_count() * static_cast<std::size_t>(grid.weights()))
      throw Error(at + "the grid has " + std::to_string(grid.log_weight.size()) + " weights, not cells x (lanes + 1)");
    grid_lo_ = grid.lo;
    grid_scale_ = grid.scale();
    grid_cells_ = grid.cells;
    factor_stride_ = static_cast<std::size_t>(grid.weights());
    factor_.resize(grid.log_weight.size());
    for (std::size_t k = 0; k < factor_.size(); ++k)
      factor_[k] = static_cast<float>(std::exp(std::clamp(double(grid.log_weight[k]), -kMaxLogVisibility, kMaxLogVisibility)));
  }

  // The luminaires of the cluster in lane k of node: a cluster of one holds its luminaire in
  // child[k] (no load from order_, a cache miss in a large tree), a larger one its first in order_.
  std::span<const std::uint32_t> members(const WideNode& node, int k) const {
    if (node.count[k] == 1) return {&node.child[k], 1};
    return {order_.data() + node.child[k], node.count[k]};
  }

  // The luminaire of the cluster for u, its probability times p.
  std::optional<SampledLight> from_cluster(std::span<const std::uint32_t> cluster,
                                           const LightSampleContext& ctx, double u, double p) const {
    std::array<double, kMaxTreeLeafSize> alpha;
    alphas(cluster, ctx, alpha);
    const std::size_t count = cluster.size();
    double cdf = 0;
    std::size_t chosen = count;
    for (std::size_t j = 0; j < count; ++j) {
      if (alpha[j] <= 0) continue;
      chosen = j;  // the last with a share
      if (u < (cdf += alpha[j])) break;
    }
    if (chosen == count) return std::nullopt;
    p *= alpha[chosen];
    if (!(p > 0)) return std::nullopt;
    return SampledLight{cluster[chosen], static_cast<float>(p)};
  }

  void alphas(std::span<const std::uint32_t> cluster, const LightSampleContext& ctx,
              std::array<double, kMaxTreeLeafSize>& alpha) const {
    // A cluster of one takes all that reaches it (the guard's rule, with nothing to estimate).
    if (cluster.size() == 1 && options_.false_zero_guard) {
      alpha[0] = 1.0;
      return;
    }
    guarded_alphas(*lights_, options_, ctx, cluster, std::span<double>(alpha.data(), cluster.size()),
                   /*uniform_if_none=*/true);
  }

  // Fills wide_[w] (already allocated, at `depth`) from the binary node b: its children, and
  // theirs where that fills the node's lanes (the widest interior child opened first), then the
  // wide nodes of the interior lanes. The two top levels have four lanes, the visibility
  // hook's 4 + 16 weighted lanes (visibility_grid.h); every other level eight.
  void collapse(std::uint32_t b, std::uint32_t w, int depth) {
    const int lanes_here = depth < 2 ? 4 : kTreeWidth;
    std::array<std::uint32_t, kTreeWidth> lanes;
    int width = 0;
    if (binary_[b].count > 0) {
      lanes[width++] = b;  // the whole tree is one cluster
    } else {
      lanes[width++] = binary_[b].index;
      lanes[width++] = binary_[b].index + 1;
    }
    while (width < lanes_here) {
      int open = -1;
      for (int k = 0; k < width; ++k)
        if (binary_[lanes[k]].count == 0 && (open < 0 || binary_[lanes[k]].radius > binary_[lanes[open]].radius))
          open = k;
      if (open < 0) break;
      const std::uint32_t first = binary_[lanes[open]].index;
      lanes[open] = first;
      lanes[width++] = first + 1;
    }
    WideNode node{};
    node.width = static_cast<std::uint8_t>(width);
    for (int k = 0; k < width; ++k) {
      const Node& c = binary_[lanes[k]];
      node.cx[k] = c.centre.x, node.cy[k] = c.centre.y, node.cz[k] = c.centre.z;
      node.radius[k] = c.radius;
      node.hx[k] = c.half.x, node.hy[k] = c.half.y, node.hz[k] = c.half.z;
      node.intensity[k] = c.intensity;
      node.ax[k] = c.axis.x, node.ay[k] = c.axis.y, node.az[k] = c.axis.z;
      node.cos_spread[k] = c.cos_spread, node.sin_spread[k] = c.sin_spread;
      node.exponent[k] = c.exponent;
      node.any_exponent |= c.exponent != 0.0f;
      node.two_sided[k] = c.two_sided ? -1 : 0;
      node.child[k] = c.count == 1 ? order_[c.index] : c.index;  // members()
      node.count[k] = c.count;
    }
    wide_[w] = node;
    for (int k = 0; k < width; ++k) {
      const Node& c = binary_[lanes[k]];
      if (c.count > 0) {
        for (const std::uint32_t i : members(node, k)) leaf_of_[i] = Slot{w, static_cast<std::uint32_t>(k)};
        continue;
      }
      const auto child = static_cast<std::uint32_t>(wide_.size());
      wide_.emplace_back();
      up_.push_back(Slot{w, static_cast<std::uint32_t>(k)});
      wide_[w].child[k] = child;
      collapse(lanes[k], child, depth + 1);
    }
  }

  // The most binary nodes a tree of n luminaires can have.
  std::size_t node_count(std::size_t n) const {
    return 2 * n / static_cast<std::size_t>(std::max(1, options_.tree_leaf_size)) + 1;
  }

  // Fills nodes[index] (already allocated) with prims[b, e) and, if they are more than a
  // cluster, allocates its two children side by side at the end of `nodes` and builds them.
  void build(std::vector<Node>& nodes, std::vector<Prim>& prims, std::size_t b, std::size_t e,
             std::uint32_t index, int depth) const {
    Node node{};
    const Box centroids = bound(prims, b, e, node);
    const std::size_t n = e - b;
    if (n <= static_cast<std::size_t>(options_.tree_leaf_size)) {
      node.index = static_cast<std::uint32_t>(b);
      node.count = static_cast<std::uint16_t>(n);
      nodes[index] = node;
      return;
    }
    const std::size_t mid = partition(prims, b, e, node, centroids, depth);
    const auto children = static_cast<std::uint32_t>(nodes.size());
    node.index = children;
    nodes[index] = node;
    nodes.resize(nodes.size() + 2);
    build(nodes, prims, b, mid, children, depth + 1);
    build(nodes, prims, mid, e, children + 1, depth + 1);
  }

  // The parallel build. Its top is the nodes of more than kSerialPrims luminaires, each split as
  // build() splits it, its two parts then made at once (in disjoint ranges of prims); a smaller
  // part is a subtree that build() makes into its own vector. splice() then lays the nodes out in
  // binary_ where the serial build() puts them: the same tree, node for node, on any threads.
  struct Part {
    Node node{};                          // a node of the top (its children's index unset)
    std::unique_ptr<Part> first, second;  // its two parts; none: a subtree, in `nodes`
    std::vector<Node> nodes;              // the subtree: nodes[0] its root, the indices into it
  };
  std::unique_ptr<Part> split(std::vector<Prim>& prims, std::size_t b, std::size_t e, int depth) const {
    auto part = std::make_unique<Part>();
    if (e - b <= kSerialPrims) {
      part->nodes.reserve(node_count(e - b));
      part->nodes.emplace_back();
      build(part->nodes, prims, b, e, 0, depth);
      return part;
    }
    // More luminaires than kSerialPrims >= kMaxTreeLeafSize: an interior node.
    const Box centroids = bound(prims, b, e, part->node);
    const std::size_t mid = partition(prims, b, e, part->node, centroids, depth);
    tbb::parallel_invoke([&] { part->first = split(prims, b, mid, depth + 1); },
                         [&] { part->second = split(prims, mid, e, depth + 1); });
    return part;
  }
  // Puts the part at binary_[index] (allocated) and its descendants at the end, in build()'s
  // order: a top node's two children side by side, then the first's descendants, then the
  // second's.
  void splice(Part& part, std::uint32_t index) {
    if (!part.first) {
      // The subtree's nodes[k], k > 0, goes to base + k; a cluster's index (into prims) stays.
      const auto base = static_cast<std::uint32_t>(binary_.size() - 1);
      const auto placed = [base](Node node) {
        if (node.count == 0) node.index += base;
        return node;
      };
      binary_[index] = placed(part.nodes[0]);
      for (std::size_t k = 1; k < part.nodes.size(); ++k) binary_.push_back(placed(part.nodes[k]));
      part.nodes = {};
      return;
    }
    Node node = part.node;
    node.index = static_cast<std::uint32_t>(binary_.size());
    binary_[index] = node;
    binary_.resize(binary_.size() + 2);
    splice(*part.first, node.index);
    splice(*part.second, node.index + 1);
  }

  // Splits prims[b, e) where the binned surface-area-orientation cost is least; returns the
  // first index of the second part (strictly inside the range).
  static std::size_t partition(std::vector<Prim>& prims, std::size_t b, std::size_t e,
                               const Node& node, const Box& centroids, int depth) {
    const glm::vec3 lo = centroids.lo, extent = centroids.hi - centroids.lo, box = 2.0f * node.half;
    const float widest = std::max(box.x, std::max(box.y, box.z));
    // The three axes' bins in one pass over the prims (each bin still adds its prims in their
    // order: the sums are those of one pass per axis).
    std::array<bool, 3> binned{};
    glm::vec3 scale(0.0f);
    for (int axis = 0; axis < 3; ++axis) {
      binned[axis] = depth < kMaxSahDepth && extent[axis] > 0.0f;
      if (binned[axis]) scale[axis] = kBins / extent[axis];
    }
    std::array<std::array<Bin, kBins>, 3> bins;
    if (binned[0] || binned[1] || binned[2])
      for (std::size_t k = b; k < e; ++k)
        for (int axis = 0; axis < 3; ++axis)
          if (binned[axis]) bins[axis][bin_of(prims[k].centroid[axis], lo[axis], scale[axis])].add(prims[k]);
    int best_axis = -1, best_split = 0;
    double best_cost = std::numeric_limits<double>::infinity();
    for (int axis = 0; axis < 3; ++axis) {
      if (!binned[axis]) continue;
      // Costs of the splits after bin s, from both ends; a thin box is penalized by its
      // widest extent over this axis's (so that splits do not make slivers). An empty bin
      // leaves the sum as it was, and its cost: only the others' are computed.
      std::array<double, kBins - 1> below{};
      Bin acc;
      double cost_acc = 0;  // acc's cost (0 while empty)
      for (int s = 0; s < kBins - 1; ++s) {
        if (bins[axis][s].count > 0) acc.add(bins[axis][s]), cost_acc = acc.cost();
        below[s] = cost_acc;
      }
      acc = Bin{};
      cost_acc = 0;
      const double thin = box[axis] > 0.0f ? double(widest / box[axis]) : 1.0;
      for (int s = kBins - 1; s > 0; --s) {
        if (bins[axis][s].count > 0) acc.add(bins[axis][s]), cost_acc = acc.cost();
        const double cost = (below[s - 1] + cost_acc) * thin;
        if (cost < best_cost) best_cost = cost, best_axis = axis, best_split = s;
      }
    }
    if (best_axis >= 0) {
      const auto middle = std::partition(prims.begin() + b, prims.begin() + e, [&](const Prim& p) {
        return bin_of(p.centroid[best_axis], lo[best_axis], scale[best_axis]) < best_split;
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
  // The importance kernel for this CPU (the same floats from either; cpu_kernels.h).
  ImportanceKernel kernel_ = use_avx2_kernels() ? tree_importance_avx2 : tree_importance_sse;
  std::vector<Node> binary_;              // the binary tree, during construction only
  std::vector<WideNode> wide_;            // wide_[0] is the root
  std::vector<Slot> up_;                  // per wide node: its parent's lane (pmf's walk up)
  std::vector<std::uint32_t> order_;      // luminaire indices, cluster by cluster
  std::vector<Slot> leaf_of_;             // per luminaire: its cluster's lane; kNone: the sun
  std::ptrdiff_t sun_ = -1;               // the sun, if in the union
  // The visibility hook: per weighted lane its parent lane (-1: the root's); per luminaire its
  // deepest weighted lane (-1: the sun); with a grid, exp(w) per cell and weight.
  std::vector<std::int32_t> lane_parent_, lane_of_;
  std::vector<float> factor_;
  std::size_t factor_stride_ = 0;
  glm::vec3 grid_lo_{0.0f}, grid_scale_{0.0f};
  glm::ivec3 grid_cells_{1};
};

}  // namespace

static_assert(kDescentFloorF == float(kTreeDescentFloor) && kDescentKeep == float(1.0 - kTreeDescentFloor));

std::unique_ptr<LightSampler> create_tree_sampler(const LightSet& lights,
                                                  const LightSamplerOptions& options) {
  if (options.tree_leaf_size < 1 || options.tree_leaf_size > kMaxTreeLeafSize)
    throw Error("tree leaf size " + std::to_string(options.tree_leaf_size) +
                " is outside [1, " + std::to_string(kMaxTreeLeafSize) + "]");
  return std::make_unique<TreeSampler>(lights, options);
}

TreeLanes tree_lanes(const LightSampler& tree) {
  const auto& t = dynamic_cast<const TreeSampler&>(tree);
  return {t.lane_parent(), t.lane_of()};
}

void tree_visibility_terms(const LightSampler& tree, const LightSampleContext& ctx, std::span<float> out) {
  dynamic_cast<const TreeSampler&>(tree).terms(ctx, out);
}

}  // namespace dl::detail
