#pragma once
// Rendering direct lighting into a film: per pixel, `spp` samples spread over the pixel's square
// (a one-pixel box filter) by the sampler's first dimension, a pinhole camera ray per sample, and
// the direct-lighting estimate at the first hit (or the emitted radiance of a luminaire seen
// directly). The camera is the scene's (camera.h); the film is film.h's; gathering reference data
// for an alpha fit, which traces the same camera rays, is reference_gathering.h.

#include <directlight/export.h>
#include <directlight/direct_lighting.h>
#include <directlight/film.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include <cstdint>
#include <functional>

namespace dl {

struct DL_API RenderOptions {
  int spp = 16;                  // samples per pixel, >= 1
  std::uint64_t seed = 0;        // the same seed gives the same image at any thread count
  SamplerType sampler = SamplerType::Sobol;  // sampler.h
  int threads = 0;               // 0: all cores
  EstimatorOptions estimator;    // mode, alpha strategy, shadow rays per viewing ray
  // Add the radiance of luminaires seen directly. Without it the film holds the reflected direct
  // light alone: the part the estimators change, with none of the camera-jitter noise of lamp
  // edges (what `dlbatch fit` compares).
  bool emitted = true;
  // Called now and then from the rendering threads with the fraction done, in [0, 1].
  std::function<void(double)> progress;
};

// What a render (or a reference-data gathering, reference_gathering.h) cost.
struct DL_API RenderStats {
  std::uint64_t camera_rays = 0;
  std::uint64_t shadow_rays = 0;
  double seconds = 0.0;
};

DL_API Film render(const Scene& scene, const RenderOptions& options, RenderStats* stats = nullptr);

}  // namespace dl
