#pragma once
// The `tree` light sampler (internal; reached through create_light_sampler).

#include <directlight/light_sampler.h>

#include <memory>

namespace dl::detail {

// A light tree over the triangle and sphere luminaires of `lights` (light_tree.cpp). Throws
// dl::Error if options.tree_leaf_size is outside [1, kMaxTreeLeafSize].
inline constexpr int kMaxTreeLeafSize = 64;
std::unique_ptr<LightSampler> create_tree_sampler(const LightSet& lights,
                                                  const LightSamplerOptions& options);

}  // namespace dl::detail
