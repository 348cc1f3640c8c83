#pragma once
// The `tree` light sampler (internal; reached through create_light_sampler).

#include <directlight/light_sampler.h>

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace dl::detail {

// A light tree over the triangle and sphere luminaires of `lights` (light_tree.cpp). Throws
// dl::Error if options.tree_leaf_size is outside [1, kMaxTreeLeafSize].
inline constexpr int kMaxTreeLeafSize = 64;
// With options.strategy == Fitted and options.model.visibility, the tree times that grid's
// weights (visibility_grid.h); throws dl::Error if the grid's lanes are not this tree's.
std::unique_ptr<LightSampler> create_tree_sampler(const LightSet& lights,
                                                  const LightSamplerOptions& options);

// What a visibility fit needs of a sampler made by create_tree_sampler: its weighted lanes'
// parents (-1: the root's lanes) and each luminaire's deepest weighted lane (-1: the sun) ...
struct DL_API TreeLanes {
  std::vector<std::int32_t> parent;
  std::vector<std::int32_t> lane_of;
};
// (Exported, though private, for the tests.)
DL_API TreeLanes tree_lanes(const LightSampler& tree);
// ... and at a shading point, into out (1 + lanes): the sun's unweighted value (-1: no sun in
// the union, or it cannot contribute), then each lane's unweighted importance (-1: impossible).
DL_API void tree_visibility_terms(const LightSampler& tree, const LightSampleContext& ctx, std::span<float> out);

}  // namespace dl::detail
