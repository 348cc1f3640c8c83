#pragma once
// Rendering direct lighting into a film: per pixel, `spp` samples spread over the pixel's square
// (a one-pixel box filter) by the sampler's first dimension, a pinhole camera ray per sample, and
// the direct-lighting estimate at the first hit (or the emitted radiance of a luminaire seen
// directly).

#include <directlight/export.h>
#include <directlight/direct_lighting.h>
#include <directlight/reference_data.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>

#include <glm/glm.hpp>

#include <cstdint>
#include <functional>
#include <vector>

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

// Scene-linear RGB radiance per pixel, row 0 at the top.
struct DL_API Film {
  int width = 0;
  int height = 0;
  std::vector<glm::vec3> mean;           // mean radiance of the pixel's samples
  // The variance of that mean as if the samples were independent (sample variance / spp): with
  // the sobol sampler an upper bound, often a loose one.
  std::vector<glm::vec3> mean_variance;

  glm::vec3 at(int x, int y) const { return mean[std::size_t(y) * width + x]; }
};

struct DL_API RenderStats {
  std::uint64_t camera_rays = 0;
  std::uint64_t shadow_rays = 0;
  double seconds = 0.0;
};

DL_API Film render(const Scene& scene, const RenderOptions& options, RenderStats* stats = nullptr);

// Reference data for fitting alpha (reference_data.h, docs/alpha_fitting.md): `pixels` pixels
// drawn at random, one camera ray through a random point of each, and at its first hit every
// luminaire's features and the moments of its own estimator over `samples` samples. Rays that
// miss give no record. Deterministic in (`seed`, `frame`) at any thread count.
struct DL_API ReferenceOptions {
  int pixels = 4096;
  int samples = 64;
  std::uint64_t seed = 0;
  int threads = 0;             // 0: all cores
  int frame = 0;               // recorded in every record, and mixed into the random numbers
  EstimatorOptions estimator;  // its mode says whether the sun is in the union (not in sun+union)
  std::function<void(double)> progress;
};

DL_API ReferenceData gather_reference(const Scene& scene, const ReferenceOptions& options,
                               RenderStats* stats = nullptr);

}  // namespace dl
