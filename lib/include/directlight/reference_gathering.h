#pragma once
// Gathering the reference data an alpha fit is made against (reference_data.h holds the data and
// its file; docs/alpha_fitting.md the method): the scene's camera rays, and at each first hit
// every luminaire's features and the moments of its own estimator. Apart from reference_data.h so
// that a reader of .dlref files (dlfit) needs nothing of the scene or the renderer.

#include <directlight/export.h>
#include <directlight/direct_lighting.h>
#include <directlight/reference_data.h>
#include <directlight/render.h>
#include <directlight/scene.h>

#include <cstdint>
#include <functional>

namespace dl {

// `pixels` pixels drawn at random, one camera ray through a random point of each, and at its
// first hit every luminaire's features and the moments of its own estimator over `samples`
// samples. Rays that miss give no record. Deterministic in (`seed`, `frame`) at any thread count.
struct DL_API ReferenceOptions {
  int pixels = 4096;
  int samples = 64;
  std::uint64_t seed = 0;
  int threads = 0;             // 0: all cores
  int frame = 0;               // recorded in every record, and mixed into the random numbers
  EstimatorOptions estimator;  // its mode says whether the sun is in the union (not in sun+union)
  std::function<void(double)> progress;  // as RenderOptions::progress
};

// `stats` (optional): camera_rays is `pixels`, shadow_rays those the moments cost.
DL_API ReferenceData gather_reference(const Scene& scene, const ReferenceOptions& options,
                                      RenderStats* stats = nullptr);

}  // namespace dl
