#pragma once
// Four LightSamples of one luminaire in SIMD lanes (internal): what the lane samplers
// (sample_triangle4, sample_solid_angle4) return, and what the per-light estimator turns into
// four shadow rays without taking the lanes apart.

#include <directlight/luminaire.h>

#include "lanes.h"

namespace dl::detail {

// LightSample's fields, lane k holding sample k (none is a delta). Left uninitialized, for the
// samplers to fill: zeroed, its 224 bytes took a `rep stos` per four samples.
struct LightSample4 {
  V4 point, normal, wi, Le;
  f4 distance, pdf;

  void set(int k, const LightSample& s) {
    set_lane(point, k, s.point);
    set_lane(normal, k, s.normal);
    set_lane(wi, k, s.wi);
    set_lane(Le, k, s.Le);
    distance[k] = s.distance;
    pdf[k] = s.pdf;
  }
  LightSample get(int k) const {
    LightSample s;
    s.point = lane(point, k);
    s.normal = lane(normal, k);
    s.wi = lane(wi, k);
    s.Le = lane(Le, k);
    s.distance = distance[k];
    s.pdf = pdf[k];
    return s;
  }
};

}  // namespace dl::detail
