#include <directlight/direct_lighting.h>
#include <directlight/render.h>

#include "sampling_math.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>

namespace dl {
namespace {

using detail::luminance;

// Pinhole camera rays (SCENE_FORMAT.md: right = forward x up, row 0 at the top).
struct PinholeCamera {
  glm::vec3 origin, forward, right, up;
  float tan_half, aspect;
  int width, height;

  explicit PinholeCamera(const Camera& c)
      : origin(c.position),
        forward(glm::normalize(c.look_at - c.position)),
        right(glm::normalize(glm::cross(forward, c.up))),
        up(glm::cross(right, forward)),
        tan_half(std::tan(glm::radians(0.5f * c.fov_y))),
        aspect(static_cast<float>(c.resolution.x) / static_cast<float>(c.resolution.y)),
        width(c.resolution.x),
        height(c.resolution.y) {}

  // The ray through image position (x, y) in pixels, (0, 0) the top-left corner.
  glm::vec3 direction(float x, float y) const {
    const float sx = (2.0f * x / static_cast<float>(width) - 1.0f) * tan_half * aspect;
    const float sy = (1.0f - 2.0f * y / static_cast<float>(height)) * tan_half;
    return glm::normalize(forward + sx * right + sy * up);
  }
};

// The shading point of a camera ray's hit, reflecting by `bsdf`: the normal turned towards the
// viewer.
ShadingPoint shading_point(const SurfaceHit& hit, const glm::vec3& dir, const Bsdf& bsdf) {
  ShadingPoint sp;
  sp.point = hit.point;
  sp.normal = glm::dot(hit.normal, dir) <= 0.0f ? hit.normal : -hit.normal;
  sp.wo = -dir;
  sp.bsdf = &bsdf;
  return sp;
}

// Runs body(begin, end) over [0, n) on `threads` threads (0: all cores).
template <typename Body>
void parallel_range(int threads, int n, int grain, const Body& body) {
  if (threads <= 0) threads = tbb::this_task_arena::max_concurrency();
  // More threads than cores is the caller's wish: lift TBB's cap for this call (else it warns
  // and silently runs fewer).
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism,
                            std::max<std::size_t>(threads, tbb::global_control::active_value(
                                                               tbb::global_control::max_allowed_parallelism)));
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, grain),
                      [&](const tbb::blocked_range<int>& r) { body(r.begin(), r.end()); });
  });
}

// Reports progress now and then from any thread, and always at the end.
class Progress {
 public:
  Progress(const std::function<void(double)>& report, int total) : report_(report), total_(total) {}
  void add(int n) {
    const int done = done_ += n;
    if (!report_) return;
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (lock.owns_lock() || done == total_) {
      if (!lock.owns_lock()) lock.lock();
      report_(static_cast<double>(done) / total_);
    }
  }

 private:
  const std::function<void(double)>& report_;
  int total_;
  std::atomic<int> done_{0};
  std::mutex mutex_;
};

// Samples traced together: their camera rays in one call to Embree's stream API, then all the
// shadow rays their estimates ask for in another. Every buffer is kept from batch to batch, so
// the render loop allocates nothing once the first batches have sized them.
class Batch {
 public:
  static constexpr std::size_t kBatch = 64;

  Batch(SamplerType type, std::uint64_t seed) : samplers_(kBatch, Sampler(type, seed)) {
    x.reserve(kBatch);
    camera_rays.reserve(kBatch);
  }

  // A new sample of pixel column x: its sampler, to start; its camera ray is camera_rays.back().
  Sampler& add(int column) {
    x.push_back(column);
    camera_rays.emplace_back();
    return samplers_[x.size() - 1];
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
    for (std::size_t j = 0; j < n; ++j) {
      if (!hits_[j]) continue;
      const glm::vec3 dir = camera_rays[j].direction;
      if (emitted) resolved_[j] += scene.emitted(*hits_[j], dir);
      const PhongBsdf bsdf(*hits_[j]->material);
      resolved_[j] += direct.shadow_rays(shading_point(*hits_[j], dir, bsdf), samplers_[j], queries_,
                                        traced);
      owners_.resize(queries_.size(), static_cast<std::uint32_t>(j));
    }
    shadow_.resize(queries_.size());
    for (std::size_t q = 0; q < queries_.size(); ++q) shadow_[q] = queries_[q].ray;
    if (blocked_size_ < queries_.size()) {
      blocked_size_ = std::max(queries_.size(), 2 * blocked_size_);
      blocked_ = std::make_unique<bool[]>(blocked_size_);
    }
    const std::span<bool> blocked(blocked_.get(), queries_.size());
    scene.occluded(shadow_, blocked);
    // Each sample's shadow rays in their order, as DirectLighting::estimate adds them.
    radiance.assign(n, glm::vec3(0.0f));
    for (std::size_t q = 0; q < queries_.size(); ++q)
      if (!blocked[q]) radiance[owners_[q]] += queries_[q].value;
    for (std::size_t j = 0; j < n; ++j) radiance[j] += resolved_[j];
    return queries_.size() + traced;
  }

  std::vector<int> x;  // the pixel column of each sample
  std::vector<Ray> camera_rays;
  std::vector<glm::vec3> radiance;

 private:
  std::vector<Sampler> samplers_;
  std::vector<std::optional<SurfaceHit>> hits_;
  std::vector<glm::vec3> resolved_;  // per sample: what needs no shadow ray (emission, MIS)
  std::vector<ShadowRay> queries_;
  std::vector<std::uint32_t> owners_;
  std::vector<Ray> shadow_;
  std::unique_ptr<bool[]> blocked_;
  std::size_t blocked_size_ = 0;
};

}  // namespace

Film render(const Scene& scene, const RenderOptions& options, RenderStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  const PinholeCamera camera(scene.camera());
  const int w = camera.width, h = camera.height;
  const int spp = std::max(1, options.spp);
  Film film;
  film.width = w;
  film.height = h;
  film.mean.assign(std::size_t(w) * h, glm::vec3(0.0f));
  film.mean_variance.assign(std::size_t(w) * h, glm::vec3(0.0f));

  const DirectLighting direct(scene, options.estimator);
  tbb::enumerable_thread_specific<std::uint64_t> shadow_rays(0);
  Progress progress(options.progress, h);

  parallel_range(options.threads, h, 1, [&](int y0, int y1) {
    std::uint64_t& rays = shadow_rays.local();
    Batch batch(options.sampler, options.seed);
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
        for (int k = 0; k < spp; ++k) {
          Sampler& sampler = batch.add(x);
          sampler.start_pixel_sample(pixel, static_cast<std::uint32_t>(k));
          const glm::vec2 jitter = sampler.get2d();
          const glm::vec3 dir = camera.direction(static_cast<float>(x) + jitter.x,
                                                 static_cast<float>(y) + jitter.y);
          batch.camera_rays.back() = Ray{camera.origin, dir};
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

ReferenceData gather_reference(const Scene& scene, const ReferenceOptions& options,
                               RenderStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  const PinholeCamera camera(scene.camera());
  const std::size_t lights = scene.lights().size();
  const int n = std::max(0, options.pixels), samples = std::max(1, options.samples);
  // The data is for fitting the union's alpha: `auto` stands for the union mode that a render
  // with `--alpha fitted` would pick, not for per-light.
  EstimatorOptions estimator = options.estimator;
  estimator.mode = resolve_mode(estimator.mode, scene.lights(), AlphaStrategy::Fitted);
  const DirectLighting direct(scene, estimator);

  // Every record in its slot, so that the file does not depend on the threads; misses dropped.
  std::vector<ReferencePoint> points(n);
  std::vector<ReferenceEntry> entries(std::size_t(n) * lights);
  std::vector<char> hit_any(n, 0);
  tbb::enumerable_thread_specific<std::uint64_t> shadow_rays(0);
  tbb::enumerable_thread_specific<std::vector<LuminaireFeatures>> features(lights);
  Progress progress(options.progress, n);
  // A stream no render reaches (its sample indices are below spp), so the reference data's
  // numbers are independent of any image's at the same seed; and one per frame, so that the
  // frames of a static shot add data instead of repeating it.
  const std::uint64_t stream = (std::uint64_t{1} << 40) + static_cast<std::uint32_t>(options.frame);

  parallel_range(options.threads, n, 16, [&](int p0, int p1) {
    std::uint64_t& rays = shadow_rays.local();
    std::vector<LuminaireFeatures>& f = features.local();
    for (int p = p0; p != p1; ++p) {
      Rng rng = Rng::for_sample(options.seed, static_cast<std::uint64_t>(p), stream);
      // 32 random bits, so that every pixel of a large image can be drawn (a float has 24).
      const std::uint64_t pixel =
          (static_cast<std::uint64_t>(rng.next_u32()) * (std::uint64_t(camera.width) * camera.height)) >> 32;
      const int x = static_cast<int>(pixel % camera.width), y = static_cast<int>(pixel / camera.width);
      const glm::vec2 jitter = rng.uniform2();
      const glm::vec3 dir = camera.direction(x + jitter.x, y + jitter.y);
      const auto hit = scene.intersect(Ray{camera.origin, dir});
      if (!hit) {
        progress.add(1);
        continue;
      }
      const PhongBsdf bsdf(*hit->material);
      const ShadingPoint sp = shading_point(*hit, dir, bsdf);
      direct.features(sp, f);
      for (std::size_t i = 0; i < lights; ++i) {
        ReferenceEntry& e = entries[std::size_t(p) * lights + i];
        e.features = f[i];
        if (!f[i].contributes) continue;
        double m1 = 0.0, m2 = 0.0;
        for (int k = 0; k < samples; ++k) {
          const double v = luminance(direct.light_estimate(i, sp, rng.uniform2(), rays));
          m1 += v;
          m2 += v * v;
        }
        e.m1 = m1 / samples;
        e.m2 = std::max(m2 / samples, e.m1 * e.m1);  // the same samples: only rounding can break it
      }
      points[p] = ReferencePoint{options.frame, x, y};
      hit_any[p] = 1;
      progress.add(1);
    }
  });

  ReferenceData data;
  data.lights = static_cast<std::uint32_t>(lights);
  data.samples = static_cast<std::uint64_t>(samples);
  data.settings = ReferenceSettings{direct.options().mode, direct.options().densities.triangles,
                                    direct.options().densities.spheres};
  for (int p = 0; p < n; ++p) {
    if (!hit_any[p]) continue;
    data.points.push_back(points[p]);
    data.entries.insert(data.entries.end(), entries.begin() + std::ptrdiff_t(p) * lights,
                        entries.begin() + std::ptrdiff_t(p + 1) * lights);
  }
  if (stats) {
    stats->camera_rays = static_cast<std::uint64_t>(n);
    stats->shadow_rays = shadow_rays.combine(std::plus<>());
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return data;
}

}  // namespace dl
