#pragma once
// The `fitted` strategy's learned visibility: the light tree's choice (light_sampler.h, `tree`)
// with each of its top nodes' importances multiplied by a weight fitted offline per cell of a
// coarse world-space grid (docs/alpha_fitting.md, "Tree x visibility").
//
// The tree descends a wide tree (4 children a node at the two top levels, 8 below) by a bound
// of each child's unoccluded contribution. Its "weighted lanes" are the children of its two top
// levels: the root's (up to 4) and those of the root's interior children (up to 16), numbered
// root first; the sun, if in the union, is weighed
// against the root as one more. At a shading point x in cell c, lane l's importance I_l(x) is
// multiplied by exp(w[c][l]) before the tree's choice among siblings,
//
//   share_l = kTreeDescentFloor / m + (1 - kTreeDescentFloor) I_l exp(w_l) / sum_siblings I_k exp(w_k)
//
// (m: the siblings that can contribute), so that w learns where the bound is wrong: a lamp behind
// a wall from here, a sun through a window. Deeper levels are the tree's own. Every w is clamped
// to [-kMaxLogVisibility, kMaxLogVisibility], and the tree's descent floor keeps every lane that
// can contribute at a share >= kTreeDescentFloor / m whatever its weight: the false-zero rule holds
// for any table. One table row per shading point, the exps taken once when the grid is loaded.

#include <directlight/export.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace dl {

inline constexpr int kMaxGridCells = 16;         // cells per axis
inline constexpr int kMaxVisibilityLanes = 20;   // 4 at the root, 16 below it
inline constexpr int kMaxVisibilityWeights = kMaxVisibilityLanes + 1;  // and the sun
inline constexpr double kMaxLogVisibility = 9.2;  // exp(-9.2) ~ 1e-4: the weights' floor
// The share of a parent's probability each child that can contribute keeps however unimportant
// (the tree's own rule, light_tree.cpp).
inline constexpr double kTreeDescentFloor = 0.01;

struct DL_API VisibilityGrid {
  glm::vec3 lo{0.0f}, hi{1.0f};  // m: the world-space box of the cells (lo < hi on every axis);
                                 // a point outside takes the nearest cell
  glm::ivec3 cells{1};           // per axis, each in [1, kMaxGridCells]
  int lanes = 0;                 // the tree's weighted lanes, in [0, kMaxVisibilityLanes]
  int tree_leaf_size = 1;        // the tree the lanes belong to (dlrender --tree-leaf-size)
  // Per cell (x fastest, then y, then z), lanes + 1 log-weights, the sun's last; each in
  // [-kMaxLogVisibility, kMaxLogVisibility].
  std::vector<float> log_weight;
  std::string source;  // the file it was read from, for messages ("" if made in code)

  int weights() const { return lanes + 1; }
  std::size_t cell_count() const {
    return static_cast<std::size_t>(cells.x) * static_cast<std::size_t>(cells.y) *
           static_cast<std::size_t>(cells.z);
  }
  // Cells per metre on each axis, what cell() multiplies by.
  glm::vec3 scale() const { return glm::vec3(cells) / (hi - lo); }
  // The cell of point p (clamped to the box; a NaN coordinate counts as the low side).
  std::size_t cell(const glm::vec3& p) const { return cell(p, lo, scale(), cells); }
  static std::size_t cell(const glm::vec3& p, const glm::vec3& lo, const glm::vec3& scale,
                          const glm::ivec3& cells) {
    std::size_t index = 0;
    for (int a = 2; a >= 0; --a) {
      const float t = std::min((p[a] - lo[a]) * scale[a], static_cast<float>(cells[a] - 1));
      const int k = t >= 0.0f ? static_cast<int>(t) : 0;
      index = index * static_cast<std::size_t>(cells[a]) + static_cast<std::size_t>(k);
    }
    return index;
  }
};

// The probabilities with which the weighted tree reaches each weighted lane, and the sun's, at one
// shading point, from the tree's unweighted terms there: `importance` per lane (-1: the lane's
// bounds prove that none of its luminaires can contribute), `sun` the sun's value (-1: no sun in
// the union, or it cannot contribute), and `parent` per lane (-1: a root lane; parents come before
// their children). `w` holds lanes + 1 log-weights (the sun's last). reach[l] includes the sun's
// complement; a luminaire below lane l is then chosen with probability reach[l] times the tree's
// own probability below l, which does not depend on w. The tree sampler computes the same in its
// descent; dlfit differentiates this function (T = ceres::Jet) to fit w.
template <typename T>
void visibility_reach(std::span<const std::int32_t> parent, std::span<const float> importance,
                      float sun, const T* w, std::span<T> reach, T& p_sun) {
  using std::exp;
  const std::size_t lanes = parent.size();
  // Weighted importances into reach for now (-1 stays -1), and the tree's total at the root.
  T tree(-1.0);
  bool tree_possible = false;
  for (std::size_t l = 0; l < lanes; ++l) {
    reach[l] = importance[l] < 0.0f ? T(-1.0) : static_cast<double>(importance[l]) * exp(w[l]);
    if (parent[l] < 0 && importance[l] >= 0.0f) {
      tree = tree_possible ? tree + reach[l] : reach[l];
      tree_possible = true;
    }
  }
  // Shares within each group of siblings (the tree's weights(), in double; it takes even shares
  // below float's normal range too), in place of the importances.
  auto shares = [&](std::int32_t group) {
    int possible = 0, width = 0;
    T total(0.0);
    for (std::size_t l = 0; l < lanes; ++l) {
      if (parent[l] != group) continue;
      ++width;
      if (importance[l] >= 0.0f) ++possible, total += reach[l];
    }
    for (std::size_t l = 0; l < lanes; ++l) {
      if (parent[l] != group) continue;
      if (possible == 0)
        reach[l] = T(1.0 / width);
      else if (importance[l] < 0.0f)
        reach[l] = T(0.0);
      else if (!(total > 0.0))
        reach[l] = T(1.0 / possible);
      else
        reach[l] = kTreeDescentFloor / possible + (1.0 - kTreeDescentFloor) * (reach[l] / total);
    }
  };
  // The sun against the tree's root (light_tree.cpp's sun_share).
  p_sun = T(0.0);
  if (sun >= 0.0f) {
    const T s = static_cast<double>(sun) * exp(w[lanes]);
    if (!tree_possible)
      p_sun = T(1.0);
    else if (!(s + tree > 0.0))
      p_sun = T(0.5);
    else
      p_sun = kTreeDescentFloor / 2 + (1.0 - kTreeDescentFloor) * (s / (s + tree));
  }
  shares(-1);
  for (std::size_t l = 0; l < lanes; ++l)
    if (parent[l] < 0) shares(static_cast<std::int32_t>(l));
  const T rest = tree_possible ? T(1.0) - p_sun : T(0.0);
  for (std::size_t l = 0; l < lanes; ++l)
    reach[l] = parent[l] < 0 ? rest * reach[l] : reach[l] * reach[static_cast<std::size_t>(parent[l])];
}

}  // namespace dl
