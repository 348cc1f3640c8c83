// Reference data for an alpha fit: the scene's camera rays through random pixels, and at each
// first hit every luminaire's features and its own estimator's moments (reference_gathering.h).
#include <directlight/camera.h>
#include <directlight/reference_gathering.h>

#include "light_tree.h"
#include "render_loop.h"
#include "sampling_math.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <vector>

namespace dl {

using detail::luminance;
using detail::parallel_range;
using detail::with_threads;
using detail::Progress;
using detail::shading_point;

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
  // The light trees' builds are parallel: on the gathering's threads.
  const DirectLighting direct =
      with_threads(options.threads, [&] { return DirectLighting(scene, estimator); });
  // The light tree a `fitted` visibility grid weighs (visibility_grid.h): its unweighted terms at
  // each point, and each luminaire's probability below its weighted lane, for dlfit.
  LightSamplerOptions tree_options;
  tree_options.strategy = AlphaStrategy::Tree;
  tree_options.exclude_sun = direct.options().mode == EstimatorMode::SunPlusUnion;
  tree_options.false_zero_guard = estimator.false_zero_guard;
  tree_options.floor = std::clamp(estimator.alpha_floor, 1e-6f, 1.0f);
  tree_options.tree_leaf_size = estimator.tree_leaf_size;
  const auto tree =
      with_threads(options.threads, [&] { return create_light_sampler(direct.lights(), tree_options); });
  const detail::TreeLanes lanes = detail::tree_lanes(*tree);
  const std::size_t terms_per_record = 1 + lanes.parent.size();

  // Every record in its slot, so that the file does not depend on the threads; misses dropped.
  std::vector<ReferencePoint> points(n);
  std::vector<ReferenceEntry> entries(std::size_t(n) * lights);
  std::vector<char> hit_any(n, 0);
  std::vector<float> tree_terms(std::size_t(n) * terms_per_record);
  tbb::enumerable_thread_specific<std::uint64_t> shadow_rays(0);
  tbb::enumerable_thread_specific<std::vector<LuminaireFeatures>> features(lights);
  tbb::enumerable_thread_specific<std::vector<float>> pmfs(lights);
  tbb::enumerable_thread_specific<std::vector<double>> reach(terms_per_record);
  Progress progress(options.progress, n);
  // A stream no render reaches (its sample indices are below spp), so the reference data's
  // numbers are independent of any image's at the same seed; and one per frame, so that the
  // frames of a static shot add data instead of repeating it.
  const std::uint64_t stream = (std::uint64_t{1} << 40) + static_cast<std::uint32_t>(options.frame);

  parallel_range(options.threads, n, 16, [&](int p0, int p1) {
    std::uint64_t& rays = shadow_rays.local();
    std::vector<LuminaireFeatures>& f = features.local();
    std::vector<float>& pmf = pmfs.local();
    std::vector<double>& to_lane = reach.local();
    for (int p = p0; p != p1; ++p) {
      Rng rng = Rng::for_sample(options.seed, static_cast<std::uint64_t>(p), stream);
      // 32 random bits, so that every pixel of a large image can be drawn (a float has 24).
      const std::uint64_t pixel =
          (static_cast<std::uint64_t>(rng.next_u32()) * (std::uint64_t(camera.width()) * camera.height())) >> 32;
      const int x = static_cast<int>(pixel % camera.width()), y = static_cast<int>(pixel / camera.width());
      const glm::vec2 jitter = rng.uniform2();
      const glm::vec3 dir = camera.direction(x + jitter.x, y + jitter.y);
      const auto hit = scene.intersect(Ray{camera.origin(), dir});
      if (!hit) {
        progress.add(1);
        continue;
      }
      ShadingPoint sp;
      shading_point(*hit, dir, *hit->bsdf, sp);
      direct.features(sp, f);
      // The tree's terms, and each luminaire's share below its lane: its pmf over the
      // probability of reaching the lane, both unweighted (w = 0).
      const LightSampleContext ctx = DirectLighting::context(sp);
      const std::span<float> terms(tree_terms.data() + std::size_t(p) * terms_per_record, terms_per_record);
      detail::tree_visibility_terms(*tree, ctx, terms);
      tree->pmfs(ctx, pmf);
      const std::vector<double> zero(terms_per_record, 0.0);
      double p_sun = 0.0;
      visibility_reach<double>(lanes.parent, terms.subspan(1), terms[0], zero.data(),
                               std::span<double>(to_lane.data(), lanes.parent.size()), p_sun);
      for (std::size_t i = 0; i < lights; ++i) {
        ReferenceEntry& e = entries[std::size_t(p) * lights + i];
        e.features = f[i];
        const std::int32_t lane = lanes.lane_of[i];
        const double below = lane >= 0 && to_lane[std::size_t(lane)] > 0 ? double(pmf[i]) / to_lane[std::size_t(lane)] : 0.0;
        e.tree_below = static_cast<float>(std::min(below, 1.0));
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
      points[p] = ReferencePoint{options.frame, x, y, sp.point};
      hit_any[p] = 1;
      progress.add(1);
    }
  });

  ReferenceData data;
  data.lights = static_cast<std::uint32_t>(lights);
  data.samples = static_cast<std::uint64_t>(samples);
  data.settings = ReferenceSettings{direct.options().mode, direct.options().densities.triangles,
                                    direct.options().densities.spheres};
  data.has_positions = true;
  data.tree_leaf_size = static_cast<std::uint32_t>(tree_options.tree_leaf_size);
  data.lane_parent = lanes.parent;
  data.lane_of = lanes.lane_of;
  for (int p = 0; p < n; ++p) {
    if (!hit_any[p]) continue;
    data.points.push_back(points[p]);
    data.tree_terms.insert(data.tree_terms.end(), tree_terms.begin() + std::ptrdiff_t(p * terms_per_record),
                           tree_terms.begin() + std::ptrdiff_t((p + 1) * terms_per_record));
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
