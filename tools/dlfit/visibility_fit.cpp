#include "visibility_fit.h"

#include "solve.h"

#include <directlight/error.h>

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

namespace dlfit {
namespace {

// --- The records pooled from every file, reduced to what the objective reads ---

struct Term {
  int lane;   // -1: the sun
  double m2;  // > 0: sum of counted_moment(m1_i, m2_i, spp) / tree_below_i over the lane's
              // luminaires (the sun: its counted moment)
};

struct Record {
  std::size_t cell = 0;
  std::span<const float> importance;  // per lane
  float sun = -1.0f;
  std::span<const Term> terms;
  double m1 = 0.0;  // sum of m1 over the contributing luminaires
};

struct Pool {
  std::vector<std::int32_t> parent;  // the lanes' parents
  std::vector<Term> terms;
  std::vector<Record> records;  // those with at least one term
  double choice_share = 1.0;    // choice_variance_share(spp)
  std::size_t total_records = 0, entry_terms = 0, dropped = 0;
};

void check_usable(std::span<const dl::ReferenceData> data) {
  if (data.empty()) throw dl::Error("no records");
  for (std::size_t k = 0; k < data.size(); ++k) {
    const std::string why = visibility_unusable(data[k]);
    if (!why.empty()) throw dl::Error("data file " + std::to_string(k + 1) + ": " + why);
    if (!same_tree(data[k], data[0]))
      throw dl::Error("data file " + std::to_string(k + 1) +
                      ": another light tree than the first file's (another scene or tree leaf size)");
  }
}

// The records' terms, grouped by lane; `cell_of` gives each record's cell.
template <typename CellOf>
Pool pool(std::span<const dl::ReferenceData> data, Weighting weighting, int spp, CellOf&& cell_of) {
  Pool p;
  p.choice_share = choice_variance_share(spp);
  p.parent = data[0].lane_parent;
  const std::size_t lanes = p.parent.size();
  struct Offsets {
    std::size_t t0, nt, cell;
    std::span<const float> terms;
    double m1;
  };
  std::vector<Offsets> offsets;
  std::vector<double> sums(lanes + 1), reach(lanes), zero(lanes + 1, 0.0);
  for (const dl::ReferenceData& d : data) {
    p.total_records += d.size();
    for (std::size_t r = 0; r < d.size(); ++r) {
      const std::span<const float> row = d.terms(r);
      double p_sun = 0.0;
      dl::visibility_reach<double>(p.parent, row.subspan(1), row[0], zero.data(), reach, p_sun);
      std::fill(sums.begin(), sums.end(), 0.0);
      double m1 = 0.0;
      std::size_t terms = 0;
      for (std::size_t i = 0; i < d.lights; ++i) {
        const dl::ReferenceEntry& e = d.record(r)[i];
        if (!e.features.contributes) continue;
        m1 += e.m1;
        if (!(e.m2 > 0.0)) continue;
        const std::int32_t lane = d.lane_of[i];
        if (e.features.is_sun ? !(p_sun > 0.0)
                              : lane < 0 || !(e.tree_below > 0.0f) || !(reach[std::size_t(lane)] > 0.0)) {
          ++p.dropped;
          continue;
        }
        const double m2 = counted_moment(e.m1, e.m2, spp);
        sums[e.features.is_sun ? lanes : std::size_t(lane)] += e.features.is_sun ? m2 : m2 / double(e.tree_below);
        ++terms;
      }
      if (terms == 0) continue;
      p.entry_terms += terms;
      const double w = weighting == Weighting::Relative ? 1.0 / (m1 * m1 + kRelativeOffset) : 1.0;
      Offsets o{p.terms.size(), 0, cell_of(d.points[r].position), row, m1 * std::sqrt(w)};
      for (std::size_t l = 0; l <= lanes; ++l)
        if (sums[l] > 0.0) p.terms.push_back({l == lanes ? -1 : static_cast<int>(l), sums[l] * w});
      o.nt = p.terms.size() - o.t0;
      offsets.push_back(o);
    }
  }
  // Spans only once the vector has stopped growing.
  p.records.reserve(offsets.size());
  for (const Offsets& o : offsets)
    p.records.push_back({o.cell, o.terms.subspan(1), o.terms[0], {p.terms.data() + o.t0, o.nt}, o.m1});
  return p;
}

// The second moment of one record at its cell's weights w.
template <typename T>
void record_terms(const Pool& p, const Record& r, const T* w, T* out) {
  std::array<T, dl::kMaxVisibilityLanes> reach;
  T p_sun;
  dl::visibility_reach<T>(p.parent, r.importance, r.sun, w, std::span<T>(reach.data(), p.parent.size()), p_sun);
  for (std::size_t j = 0; j < r.terms.size(); ++j)
    out[j] = r.terms[j].lane < 0 ? p_sun : reach[static_cast<std::size_t>(r.terms[j].lane)];
}

Evaluation evaluate(const Pool& p, const std::vector<double>& weights, std::size_t stride) {
  Evaluation e;
  e.records = p.total_records;
  e.fitted_records = p.records.size();
  e.terms = p.entry_terms;
  std::vector<double> alpha;
  double variance = 0.0;
  for (const Record& r : p.records) {
    alpha.resize(r.terms.size());
    record_terms<double>(p, r, weights.data() + r.cell * stride, alpha.data());
    double second = 0.0;
    for (std::size_t j = 0; j < r.terms.size(); ++j) second += r.terms[j].m2 / alpha[j];
    e.objective += second;
    variance += second - p.choice_share * r.m1 * r.m1;
  }
  if (!p.records.empty()) e.predicted_variance = variance / static_cast<double>(p.records.size());
  return e;
}

// --- Ceres ---

// One record: r_j = sqrt(M_j / cost_scale) / sqrt(reach_j(w)).
struct RecordCost {
  const Pool* pool;
  const Record* record;
  std::vector<double> weight;  // sqrt(M_j / cost_scale)

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    record_terms<T>(*pool, *record, parameters[0], residuals);
    for (std::size_t j = 0; j < record->terms.size(); ++j) residuals[j] = weight[j] / sqrt(residuals[j]);
    return true;
  }
};

// s (a - b) for two blocks of k weights (the smoothness between neighbouring cells), or s a for
// one (the pull towards 0).
class Linear final : public ceres::CostFunction {
 public:
  Linear(int k, double s, bool pair) : k_(k), s_(s), pair_(pair) {
    set_num_residuals(k);
    mutable_parameter_block_sizes()->push_back(k);
    if (pair) mutable_parameter_block_sizes()->push_back(k);
  }
  bool Evaluate(double const* const* x, double* r, double** jacobians) const override {
    for (int i = 0; i < k_; ++i) r[i] = s_ * (x[0][i] - (pair_ ? x[1][i] : 0.0));
    if (!jacobians) return true;
    for (int b = 0; b < (pair_ ? 2 : 1); ++b) {
      if (!jacobians[b]) continue;
      std::fill(jacobians[b], jacobians[b] + k_ * k_, 0.0);
      for (int i = 0; i < k_; ++i) jacobians[b][i * k_ + i] = b == 0 ? s_ : -s_;
    }
    return true;
  }

 private:
  int k_;
  double s_;
  bool pair_;
};

constexpr double kPullToZero = 1e-4;  // per weight, over the cells: only where nothing else acts

// The grid's box and cells around the records' positions.
dl::VisibilityGrid make_grid(std::span<const dl::ReferenceData> data, int cells_on_longest) {
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
  for (const dl::ReferenceData& d : data)
    for (const dl::ReferencePoint& pt : d.points) lo = glm::min(lo, pt.position), hi = glm::max(hi, pt.position);
  if (!(lo.x <= hi.x)) lo = hi = glm::vec3(0.0f);
  // A margin so that no axis is empty, and no recorded point sits on the box's far face.
  const float size = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  const float largest = std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x), std::abs(hi.y), std::abs(hi.z)});
  const float margin = std::max(1e-3f * size, 1e-4f * (1.0f + largest));
  dl::VisibilityGrid g;
  g.lo = lo - margin;
  g.hi = hi + margin;
  const glm::vec3 extent = g.hi - g.lo;
  const float longest = std::max({extent.x, extent.y, extent.z});
  for (int a = 0; a < 3; ++a)
    g.cells[a] = std::clamp(static_cast<int>(std::lround(cells_on_longest * extent[a] / longest)), 1, cells_on_longest);
  g.lanes = static_cast<int>(data[0].lanes());
  g.tree_leaf_size = static_cast<int>(data[0].tree_leaf_size);
  g.log_weight.assign(g.cell_count() * static_cast<std::size_t>(g.weights()), 0.0f);
  return g;
}

}  // namespace

std::string visibility_unusable(const dl::ReferenceData& d) {
  if (!d.has_positions)
    return "no shading-point positions (version 1 or 2 data): gather it again with this dlrender, "
           "or fit --family features";
  if (d.lane_of.empty()) return "no light-tree terms (data not made by dlrender): fit --family features";
  return {};
}

bool same_tree(const dl::ReferenceData& a, const dl::ReferenceData& b) {
  return a.tree_leaf_size == b.tree_leaf_size && a.lane_parent == b.lane_parent && a.lane_of == b.lane_of;
}

std::string visibility_formula() {
  return "alpha_i = reach_l(i) tree_below_i: the light tree's choice with the importance I_l of each "
         "lane l of its two top levels (and the sun's) times exp(w[cell(x)][l]), share_l = 0.01 / m + "
         "0.99 I_l exp(w_l) / sum_siblings I_k exp(w_k)";
}

Evaluation evaluate_visibility(std::span<const dl::ReferenceData> data, const dl::VisibilityGrid& grid,
                               Weighting weighting, int spp) {
  check_usable(data);
  if (grid.lanes != static_cast<int>(data[0].lanes()) ||
      grid.tree_leaf_size != static_cast<int>(data[0].tree_leaf_size))
    throw dl::Error("the visibility grid's tree (" + std::to_string(grid.lanes) + " lanes, leaf size " +
                    std::to_string(grid.tree_leaf_size) + ") is not the data's (" +
                    std::to_string(data[0].lanes()) + " lanes, leaf size " +
                    std::to_string(data[0].tree_leaf_size) + ")");
  const glm::vec3 scale = grid.scale();
  const Pool p = pool(data, weighting, spp, [&](const glm::vec3& x) { return dl::VisibilityGrid::cell(x, grid.lo, scale, grid.cells); });
  const std::vector<double> w(grid.log_weight.begin(), grid.log_weight.end());
  return evaluate(p, w, static_cast<std::size_t>(grid.weights()));
}

VisibilityFitResult fit_visibility(std::span<const dl::ReferenceData> data, const VisibilityFitOptions& options) {
  check_usable(data);
  VisibilityFitResult result;
  result.grid = make_grid(data, std::clamp(options.grid, 1, dl::kMaxGridCells));
  dl::VisibilityGrid& grid = result.grid;
  const glm::vec3 scale = grid.scale();
  const Pool p = pool(data, options.weighting, options.spp,
                      [&](const glm::vec3& x) { return dl::VisibilityGrid::cell(x, grid.lo, scale, grid.cells); });
  if (p.total_records == 0) throw dl::Error("no records");
  if (p.records.empty()) throw dl::Error("nothing to fit: every luminaire's second moment is 0");
  result.dropped_terms = p.dropped;

  const auto k = static_cast<std::size_t>(grid.weights());
  const std::size_t cells = grid.cell_count();
  std::vector<double> w(cells * k, 0.0);
  result.before = evaluate(p, w, k);
  const double scale_cost = result.before.objective;
  if (!std::isfinite(scale_cost) || !(scale_cost > 0.0))
    throw dl::Error("the objective at the start is " + std::to_string(scale_cost) + ", not a finite positive number");

  // --- The problem: the data, the smoothness between neighbouring cells, the pull to 0 ---
  ceres::Problem problem;
  for (std::size_t c = 0; c < cells; ++c) problem.AddParameterBlock(w.data() + c * k, static_cast<int>(k));
  for (const Record& r : p.records) {
    auto cost = std::make_unique<RecordCost>();
    cost->pool = &p;
    cost->record = &r;
    for (const Term& t : r.terms) cost->weight.push_back(std::sqrt(t.m2 / scale_cost));
    auto* function = new ceres::DynamicAutoDiffCostFunction<RecordCost, dl::kMaxVisibilityWeights>(cost.release());
    function->AddParameterBlock(static_cast<int>(k));
    function->SetNumResiduals(static_cast<int>(r.terms.size()));
    problem.AddResidualBlock(function, nullptr, w.data() + r.cell * k);
  }
  const glm::ivec3 n = grid.cells;
  const std::size_t pairs = std::size_t(n.x - 1) * n.y * n.z + std::size_t(n.x) * (n.y - 1) * n.z +
                            std::size_t(n.x) * n.y * (n.z - 1);
  const double smooth = std::sqrt(std::max(0.0, options.smoothness) / static_cast<double>(std::max<std::size_t>(1, pairs)));
  for (int z = 0; z < n.z; ++z)
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const std::size_t c = (std::size_t(z) * n.y + y) * n.x + x;
        problem.AddResidualBlock(new Linear(static_cast<int>(k), std::sqrt(kPullToZero / double(cells)), false), nullptr,
                                 w.data() + c * k);
        if (smooth <= 0.0) continue;
        const std::size_t next[3] = {x + 1 < n.x ? c + 1 : c, y + 1 < n.y ? c + std::size_t(n.x) : c,
                                     z + 1 < n.z ? c + std::size_t(n.x) * n.y : c};
        for (std::size_t d : next)
          if (d != c)
            problem.AddResidualBlock(new Linear(static_cast<int>(k), smooth, true), nullptr, w.data() + c * k, w.data() + d * k);
      }
  for (std::size_t c = 0; c < cells; ++c)
    for (std::size_t j = 0; j < k; ++j) {
      problem.SetParameterLowerBound(w.data() + c * k, static_cast<int>(j), -dl::kMaxLogVisibility);
      problem.SetParameterUpperBound(w.data() + c * k, static_cast<int>(j), dl::kMaxLogVisibility);
    }

  // --- The solve ---
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // The normal equations are block-sparse: each cell's weights couple with its own and its
  // neighbours' only.
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = std::max(1, options.max_iterations);
  solver.num_threads = dlfit::solver_threads(options.threads);
  solver.function_tolerance = 1e-7;
  // The projected line search that Ceres adds for bounds, by bisection: it then needs the cost
  // alone at its trial points, not the Jacobian (cubic interpolation evaluated it 3 times per
  // step; the fits end at the same objective).
  solver.line_search_interpolation_type = ceres::BISECTION;
  dlfit::solve(solver, problem, options.stop, scale_cost, result);

  // The weights as dlrender reads them (floats), evaluated as such.
  for (std::size_t j = 0; j < w.size(); ++j) {
    grid.log_weight[j] = static_cast<float>(std::clamp(w[j], -dl::kMaxLogVisibility, dl::kMaxLogVisibility));
    w[j] = grid.log_weight[j];
  }
  result.after = evaluate(p, w, k);
  if (!std::isfinite(result.after.objective)) throw dl::Error("the objective after the fit is not finite");
  // The regularizer can cost more than the data gains; never hand back worse data than the tree's.
  if (result.after.objective > result.before.objective) {
    std::fill(grid.log_weight.begin(), grid.log_weight.end(), 0.0f);
    result.after = result.before;
  }
  return result;
}

}  // namespace dlfit
