#include <directlight/direct_lighting.h>
#include <directlight/render.h>

#include <directlight/camera.h>

#include "lanes.h"
#include "render_loop.h"
#include "sampler_batch.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <optional>
#include <span>

namespace dl {
namespace {

using detail::parallel_range;
using detail::with_threads;
using detail::Progress;
using detail::shading_point;

// The camera rays through (x + jitter[l].x, y + jitter[l].y), l < n, into out: direction()'s
// steps four samples at a time in SIMD lanes (its square root and three divisions a sample were
// half of the loop's time), the same rays to the bit.
void camera_rays(const PinholeCamera& camera, int x, int y, const glm::vec2* jitter, std::size_t n, Ray* out) {
  using detail::f4;
  using detail::V4;
  const float w = static_cast<float>(camera.width()), h = static_cast<float>(camera.height());
  const float px = static_cast<float>(x), py = static_cast<float>(y);
  std::size_t l = 0;
  for (; l + 4 <= n; l += 4) {
    const f4 jx{jitter[l].x, jitter[l + 1].x, jitter[l + 2].x, jitter[l + 3].x};
    const f4 jy{jitter[l].y, jitter[l + 1].y, jitter[l + 2].y, jitter[l + 3].y};
    const f4 sx = (2.0f * (px + jx) / w - 1.0f) * camera.tan_half() * camera.aspect();
    const f4 sy = (1.0f - 2.0f * (py + jy) / h) * camera.tan_half();
    const V4 v = detail::splat4(camera.forward()) + sx * detail::splat4(camera.right()) + sy * detail::splat4(camera.up());
    const V4 d = v * (1.0f / detail::sqrt4(detail::dot(v, v)));  // glm::normalize
    for (int k = 0; k < 4; ++k) out[l + k] = Ray{camera.origin(), detail::lane(d, k)};
  }
  for (; l < n; ++l) out[l] = Ray{camera.origin(), camera.direction(px + jitter[l].x, py + jitter[l].y)};
}

// Samples traced together: their camera rays in one call to Embree's stream API, then all the
// shadow rays their estimates ask for in another, grouped by luminaire and traced as a coherent
// stream (Embree then gathers them into packets): the rays of one batch to one luminaire leave
// a few neighbouring pixels for the same target. One thread, against the same rays in the
// estimates' order and incoherent: cornell32 0.82x the time, sunroom 0.89x, cornell2 0.93x,
// spheres 0.94x (bench/README.md); the images are the same to the bit. Every buffer is kept from
// batch to batch, so the render loop allocates nothing once the first batches have sized them.
class Batch {
 public:
  static constexpr std::size_t kBatch = 64;
  // Luminaires are grouped by index >> shift into at most kGroups groups (a counting sort): one
  // group per luminaire up to kGroups, else runs of neighbouring indices (a scene's order keeps
  // a mesh light's triangles together).
  static constexpr std::size_t kGroups = 64;

  Batch(SamplerType type, std::uint64_t seed, std::size_t lights)
      : samplers_(kBatch, Sampler(type, seed)) {
    while (lights > 1 && ((lights - 1) >> shift_) >= kGroups) ++shift_;
    x.reserve(kBatch);
    camera_rays.reserve(kBatch);
  }

  // n new samples of pixel column x (n <= kBatch - size()): their samplers, to start; their
  // camera rays are the last n of camera_rays.
  Sampler* add(int column, std::size_t n) {
    const std::size_t first = x.size();
    x.resize(first + n, column);
    camera_rays.resize(first + n);
    return &samplers_[first];
  }
  std::size_t size() const { return x.size(); }
  bool full() const { return x.size() == kBatch; }
  void clear() {
    x.clear();
    camera_rays.clear();
  }

  // Traces the batch: radiance[j] is sample j's estimate. Returns the shadow rays cast.
  std::size_t trace(const Scene& scene, const DirectLighting& direct, bool emitted) {
    const std::size_t n = size();
    std::uint64_t traced = 0;  // by the estimator itself (MIS's BSDF samples)
    hits_.resize(n);
    resolved_.assign(n, glm::vec3(0.0f));
    scene.intersect(camera_rays, hits_, true);
    queries_.clear();
    owners_.clear();
    points_.clear();
    point_samplers_.clear();
    point_owners_.clear();
    for (std::size_t j = 0; j < n; ++j) {
      if (!hits_[j]) continue;
      const glm::vec3& dir = camera_rays[j].direction;
      if (emitted) resolved_[j] += scene.emitted(*hits_[j], dir);
      shading_point(*hits_[j], dir, *hits_[j]->bsdf, points_.emplace_back());
      point_samplers_.push_back(&samplers_[j]);
      point_owners_.push_back(static_cast<std::uint32_t>(j));
    }
    point_resolved_.assign(points_.size(), glm::vec3(0.0f));
    direct.shadow_rays(points_, point_samplers_, queries_, owners_, point_resolved_, traced);
    if (points_.size() < n)  // a point's index to its sample's (the same where every ray hit)
      for (std::uint32_t& o : owners_) o = point_owners_[o];
    for (std::size_t k = 0; k < points_.size(); ++k) resolved_[point_owners_[k]] += point_resolved_[k];
    group_rays();
    if (blocked_size_ < queries_.size()) {
      blocked_size_ = std::max(queries_.size(), 2 * blocked_size_);
      blocked_ = std::make_unique<bool[]>(blocked_size_);
    }
    const std::span<bool> blocked(blocked_.get(), queries_.size());
    scene.occluded(shadow_, blocked, true);
    // Each sample's shadow rays in their order, as DirectLighting::estimate adds them.
    radiance.assign(n, glm::vec3(0.0f));
    for (std::size_t q = 0; q < queries_.size(); ++q)
      if (!blocked[slot_[q]]) radiance[owners_[q]] += queries_[q].value;
    for (std::size_t j = 0; j < n; ++j) radiance[j] += resolved_[j];
    return queries_.size() + traced;
  }

  std::vector<int> x;  // the pixel column of each sample
  std::vector<Ray> camera_rays;
  std::vector<glm::vec3> radiance;

 private:
  // shadow_: the queries' rays grouped by luminaire; slot_[q]: where query q's ray is in it.
  void group_rays() {
    const std::size_t m = queries_.size();
    shadow_.resize(m);
    slot_.resize(m);
    // Per-light's rays come luminaire by luminaire: already grouped (the counting's increments of
    // one counter after another were a chain of store-to-load waits).
    std::size_t sorted = 1;
    while (sorted < m && queries_[sorted - 1].light <= queries_[sorted].light) ++sorted;
    if (sorted >= m) {
      for (std::size_t q = 0; q < m; ++q) {
        slot_[q] = static_cast<std::uint32_t>(q);
        shadow_[q] = queries_[q].ray;
      }
      return;
    }
    std::size_t start[kGroups + 1] = {};
    for (const ShadowRay& q : queries_) ++start[(q.light >> shift_) + 1];
    for (std::size_t g = 1; g <= kGroups; ++g) start[g] += start[g - 1];
    for (std::size_t q = 0; q < m; ++q) {
      const std::size_t at = start[queries_[q].light >> shift_]++;
      slot_[q] = static_cast<std::uint32_t>(at);
      shadow_[at] = queries_[q].ray;
    }
  }

  std::vector<Sampler> samplers_;
  unsigned shift_ = 0;
  std::vector<std::optional<SurfaceHit>> hits_;
  std::vector<glm::vec3> resolved_;  // per sample: what needs no shadow ray (emission, MIS)
  std::vector<ShadingPoint> points_;  // the hits' shading points, and per point its sample's
  std::vector<Sampler*> point_samplers_;  // sampler, index and resolved part
  std::vector<std::uint32_t> point_owners_;
  std::vector<glm::vec3> point_resolved_;
  std::vector<ShadowRay> queries_;
  std::vector<std::uint32_t> owners_;
  std::vector<Ray> shadow_;
  std::vector<std::uint32_t> slot_;
  std::unique_ptr<bool[]> blocked_;
  std::size_t blocked_size_ = 0;
};

}  // namespace

Film render(const Scene& scene, const RenderOptions& options, RenderStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  const PinholeCamera camera(scene.camera());
  const int w = camera.width(), h = camera.height();
  const int spp = std::max(1, options.spp);
  Film film;
  film.width = w;
  film.height = h;
  film.mean.assign(std::size_t(w) * h, glm::vec3(0.0f));
  film.mean_variance.assign(std::size_t(w) * h, glm::vec3(0.0f));

  // Its light tree's build is parallel: on the render's threads.
  const DirectLighting direct =
      with_threads(options.threads, [&] { return DirectLighting(scene, options.estimator); });
  // Per-light from kPairedSpp samples a pixel: the jitter on Sobol's dimensions 2 and 3, every
  // luminaire's point at a Lambertian point on 0 and 1 at its index (Sampler::get2d_paired), so
  // that penumbrae, edges in the pixel and the luminaire at once, are stratified in 4D. Image MSE
  // against the padded get2d (bench/sampler_pairing.md): 0.68-0.97x at 32-128 spp on cornell2,
  // cornell32 and spheres; below 32 it lost up to 1.7x (spheres at 8 spp), the jitter's own
  // projection being a (0, m, 2)-net only for some m.
  constexpr int kPairedSpp = 32;
  const bool paired = direct.options().mode == EstimatorMode::PerLight && spp >= kPairedSpp;
  tbb::enumerable_thread_specific<std::uint64_t> shadow_rays(0);
  Progress progress(options.progress, h);

  parallel_range(options.threads, h, 1, [&](int y0, int y1) {
    std::uint64_t& rays = shadow_rays.local();
    Batch batch(options.sampler, options.seed, direct.lights().size());
    std::vector<glm::dvec3> sum(w), sum2(w);
    for (int y = y0; y != y1; ++y) {
      std::fill(sum.begin(), sum.end(), glm::dvec3(0.0));
      std::fill(sum2.begin(), sum2.end(), glm::dvec3(0.0));
      // The row's samples in batches of kBatch, pixel by pixel: the camera rays of one batch
      // are a few neighbouring pixels' (coherent), then all their shadow rays are traced.
      auto trace = [&] {
        rays += batch.trace(scene, direct, options.emitted);
        for (std::size_t j = 0; j < batch.size(); ++j) {
          const glm::dvec3 v(batch.radiance[j]);
          sum[batch.x[j]] += v;
          sum2[batch.x[j]] += v * v;
        }
        batch.clear();
      };
      for (int x = 0; x < w; ++x) {
        const std::size_t pixel = std::size_t(y) * w + x;
        for (int k = 0; k < spp;) {
          const std::size_t n = std::min<std::size_t>(spp - k, Batch::kBatch - batch.size());
          Sampler* samplers = batch.add(x, n);
          Ray* first = batch.camera_rays.data() + (batch.size() - n);
          glm::vec2 jitter[Batch::kBatch];
          detail::SamplerBatch::start(samplers, n, pixel, static_cast<std::uint32_t>(k), paired, jitter);
          camera_rays(camera, x, y, jitter, n, first);
          k += static_cast<int>(n);
          if (batch.full()) trace();
        }
      }
      if (batch.size()) trace();
      const double n = spp;
      for (int x = 0; x < w; ++x) {
        const std::size_t pixel = std::size_t(y) * w + x;
        const glm::dvec3 mean = sum[x] / n;
        film.mean[pixel] = glm::vec3(mean);
        const glm::dvec3 squares = glm::max(sum2[x] - sum[x] * mean, 0.0);  // sum of (v - mean)^2
        film.mean_variance[pixel] = spp > 1 ? glm::vec3(squares / (n * (n - 1.0))) : glm::vec3(0.0f);
      }
      progress.add(1);
    }
  });

  if (stats) {
    stats->camera_rays = std::uint64_t(w) * h * spp;
    stats->shadow_rays = shadow_rays.combine(std::plus<>());
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return film;
}

}  // namespace dl
