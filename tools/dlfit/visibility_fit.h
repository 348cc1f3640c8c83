#pragma once
// dlfit's fit of the learned visibility (docs/alpha_fitting.md, "Tree x visibility"): the grid of
// log-weights w[cell][lane] (dl::VisibilityGrid) that minimizes, over reference records of
// version 3 (each with its shading point's position and the light tree's terms there),
//
//   objective(w) = sum_r sum_i (m2_ri - (1 - s) m1_ri^2) / alpha_ri(w)
//                  + smoothness * mean over neighbouring cells (a, b) of sum_l (w_al - w_bl)^2
//
// with alpha_ri(w) = reach_lane(i)(w) * tree_below_i (dl::visibility_reach), the data term
// scaled to 1 at w = 0 (the tree's own choice, the start), s = choice_variance_share(spp) as in
// fit.h (the strata of dlrender's Sobol sampler). Ceres solves it as least squares:
// per record one residual block on its cell's weights with r = sqrt(M_l / reach_l), M_l the
// record's sum of (m2_i - (1 - s) m1_i^2) / tree_below_i over the luminaires below lane l (and the sun's m2 over its
// share), plus one linear block per neighbouring pair of cells and a faint pull of every weight
// towards 0 (so that weights no record moves stay at 0).

#include "fit.h"

#include <directlight/reference_data.h>
#include <directlight/visibility_grid.h>

#include <cstddef>
#include <functional>
#include <span>
#include <string>

namespace dlfit {

inline constexpr int kDefaultGridCells = 6;        // dlfit --grid: cells along the longest axis
inline constexpr double kDefaultSmoothness = 0.001;  // dlfit --smoothness

struct VisibilityFitOptions {
  int grid = kDefaultGridCells;  // cells along the box's longest axis, in [1, dl::kMaxGridCells];
                                 // the other axes in proportion (at least 1)
  double smoothness = kDefaultSmoothness;  // >= 0
  int spp = kDefaultSpp;  // as FitOptions::spp
  int max_iterations = 200;
  int threads = 0;  // 0: all cores
  Weighting weighting = Weighting::Absolute;
  std::function<bool()> stop;  // as FitOptions::stop
};

struct VisibilityFitResult {
  dl::VisibilityGrid grid;  // the fitted weights, as floats (what dlrender renders with)
  Evaluation before;        // at w = 0: the tree's own choice
  Evaluation after;         // at grid (the data term alone)
  // Entries with m2 > 0 that the tree cannot choose at all (tree_below or the lane's reach 0):
  // no weight changes their share, so they are left out of both evaluations (0 in dlrender's data).
  std::size_t dropped_terms = 0;
  // Ceres' account, as FitResult's.
  std::string summary, termination, message;
  int iterations = 0;
  double seconds = 0.0, initial_cost = 0.0, final_cost = 0.0, cost_scale = 1.0;
  bool successful = false;
};

// Why `d` cannot carry a visibility fit ("" if it can): no positions (versions 1 and 2), or no
// tree terms.
std::string visibility_unusable(const dl::ReferenceData& d);
// Whether two data sets have the same tree (leaf size, lanes, each luminaire's lane).
bool same_tree(const dl::ReferenceData& a, const dl::ReferenceData& b);

// Throws dl::Error without solving when the data is unusable (visibility_unusable), of different
// trees, has no records or no term, or a non-finite objective at the start; and when Ceres gives
// no usable solution.
VisibilityFitResult fit_visibility(std::span<const dl::ReferenceData> data,
                                   const VisibilityFitOptions& options = {});

// The grid on the data (the data term only). Throws dl::Error when the data is unusable or the
// grid's lanes are not the data's.
Evaluation evaluate_visibility(std::span<const dl::ReferenceData> data, const dl::VisibilityGrid& grid,
                               Weighting weighting = Weighting::Absolute, int spp = kDefaultSpp);

// The family as one line, for params.json.
std::string visibility_formula();

}  // namespace dlfit
