#pragma once
// What dlfit's two fits (fit.cpp, visibility_fit.cpp) share around ceres::Solve: the thread
// count, a stop request honoured between iterations, and the solver's account copied into their
// results.

#include <directlight/error.h>

#include <ceres/ceres.h>

#include <algorithm>
#include <functional>
#include <string>
#include <thread>

namespace dlfit {

// `threads` solver threads; 0: all cores.
inline int solver_threads(int threads) {
  return threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Solves `problem` with `solver` (made silent here) and fills result's summary, termination,
// message, iterations, seconds, costs (and cost_scale) and successful. A stop request ends the
// solve between iterations (an exception must not unwind through Ceres) and then throws; so does
// a solution the solver calls unusable.
template <typename Result>
void solve(ceres::Solver::Options solver, ceres::Problem& problem, const std::function<bool()>& stop,
           double cost_scale, Result& result) {
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  struct StopCallback : ceres::IterationCallback {
    const std::function<bool()>& stop;
    explicit StopCallback(const std::function<bool()>& s) : stop(s) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
      return stop && stop() ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
    }
  } stop_callback(stop);
  solver.callbacks.push_back(&stop_callback);
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (stop && stop()) throw dl::Error("the fit was stopped");

  result.summary = summary.BriefReport();
  result.termination = ceres::TerminationTypeToString(summary.termination_type);
  result.message = summary.message;
  // Steps taken, successful or not: Ceres' list of iterations starts with the start point.
  result.iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  result.seconds = summary.total_time_in_seconds;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.cost_scale = cost_scale;
  result.successful = summary.IsSolutionUsable();
  if (!result.successful)
    throw dl::Error("the solver found no usable solution (" + result.termination + "): " + summary.message);
}

}  // namespace dlfit
