#pragma once
// What the renderer (render.cpp) and the reference-data gathering (reference_gathering.cpp) share,
// so that both trace the same shading points on the same threads: a camera ray's shading point,
// the parallel loop with the caller's thread count, and the progress reports.

#include <directlight/direct_lighting.h>
#include <directlight/scene.h>

#include <glm/glm.hpp>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <functional>
#include <mutex>

namespace dl::detail {

// The shading point of a camera ray's hit, reflecting by `bsdf`: the normal turned towards the
// viewer. Written into `sp` field by field (the render loop's are in a vector: a copy from a
// returned one read it back just after storing it, a stall per sample).
inline void shading_point(const SurfaceHit& hit, const glm::vec3& dir, const Bsdf& bsdf, ShadingPoint& sp) {
  sp.point = hit.point;
  sp.normal = glm::dot(hit.normal, dir) <= 0.0f ? hit.normal : -hit.normal;
  sp.wo = -dir;
  sp.bsdf = &bsdf;
}

// Returns f() run on `threads` threads (0: all cores): TBB's work inside it, a parallel loop or
// the light tree's parallel build, uses no more.
template <typename F>
auto with_threads(int threads, const F& f) -> decltype(f()) {
  if (threads <= 0) threads = tbb::this_task_arena::max_concurrency();
  // More threads than cores is the caller's wish: lift TBB's cap for this call (else it warns
  // and silently runs fewer).
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism,
                            std::max<std::size_t>(threads, tbb::global_control::active_value(
                                                               tbb::global_control::max_allowed_parallelism)));
  tbb::task_arena arena(threads);
  return arena.execute(f);
}

// Runs body(begin, end) over [0, n) on `threads` threads (0: all cores).
template <typename Body>
void parallel_range(int threads, int n, int grain, const Body& body) {
  with_threads(threads, [&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, grain),
                      [&](const tbb::blocked_range<int>& r) { body(r.begin(), r.end()); });
  });
}

// Reports progress now and then from any thread, and always at the end.
class Progress {
 public:
  Progress(const std::function<void(double)>& report, int total) : report_(report), total_(total) {}
  void add(int n) {
    const int done = done_ += n;
    if (!report_) return;
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (lock.owns_lock() || done == total_) {
      if (!lock.owns_lock()) lock.lock();
      report_(static_cast<double>(done) / total_);
    }
  }

 private:
  const std::function<void(double)>& report_;
  int total_;
  std::atomic<int> done_{0};
  std::mutex mutex_;
};

}  // namespace dl::detail
