// The light tree's two importance kernels (tree_importance.h): the AVX2 one, which the tree
// calls where the CPU has AVX2, gives the SSE one's floats to the bit on every entry, so that an
// image is the same on any x86-64 CPU. Random nodes and shading points, with the cases that take
// other paths: points inside a child's bounding sphere, children behind the tangent plane or
// facing away, zero and overflowing intensities, cos^m emission, all-impossible and all-zero
// lanes.

#include "tree_importance.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <tuple>

namespace {

using dl::detail::f8;
using dl::detail::ImportanceParts;
using dl::detail::LaneChoice;
using dl::detail::LaneWeights;
using dl::detail::ImportancePoint;
using dl::detail::WideNode;

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

struct Random {
  std::mt19937 rng{20261225};
  float uniform(float lo, float hi) { return std::uniform_real_distribution<float>(lo, hi)(rng); }
  bool coin(double p) { return std::bernoulli_distribution(p)(rng); }
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); }
};

WideNode random_node(Random& r) {
  WideNode node{};
  node.width = static_cast<std::uint8_t>(r.integer(1, dl::detail::kTreeWidth));
  for (int k = 0; k < node.width; ++k) {
    node.cx[k] = r.uniform(-2, 2), node.cy[k] = r.uniform(-2, 2), node.cz[k] = r.uniform(-2, 2);
    node.hx[k] = r.coin(0.1) ? 0.0f : r.uniform(0, 0.5f);
    node.hy[k] = r.uniform(0, 0.5f), node.hz[k] = r.uniform(0, 0.5f);
    node.radius[k] = std::sqrt(node.hx[k] * node.hx[k] + node.hy[k] * node.hy[k] + node.hz[k] * node.hz[k]);
    node.intensity[k] = r.coin(0.05) ? 0.0f : (r.coin(0.05) ? 3e38f : r.uniform(0, 10));
    float ax = r.uniform(-1, 1), ay = r.uniform(-1, 1), az = r.uniform(-1, 1);
    const float length = std::sqrt(ax * ax + ay * ay + az * az) + 1e-6f;
    node.ax[k] = ax / length, node.ay[k] = ay / length, node.az[k] = az / length;
    node.cos_spread[k] = r.coin(0.1) ? -1.0f : r.uniform(-1, 1);
    node.sin_spread[k] = std::sqrt(std::max(0.0f, 1 - node.cos_spread[k] * node.cos_spread[k]));
    node.exponent[k] = r.coin(0.2) ? r.uniform(0.5f, 20) : 0.0f;
    node.any_exponent |= node.exponent[k] != 0.0f;
    node.two_sided[k] = r.coin(0.3) ? -1 : 0;
  }
  return node;
}

ImportancePoint random_shading(Random& r, const WideNode& node) {
  // Near a child's centre at times: inside its bounding sphere.
  const int k = r.integer(0, node.width - 1);
  const bool near = r.coin(0.2);
  ImportancePoint sh;
  sh.px = near ? node.cx[k] + r.uniform(-0.1f, 0.1f) : r.uniform(-3, 3);
  sh.py = near ? node.cy[k] + r.uniform(-0.1f, 0.1f) : r.uniform(-3, 3);
  sh.pz = near ? node.cz[k] + r.uniform(-0.1f, 0.1f) : r.uniform(-3, 3);
  const float n[3] = {r.uniform(-1, 1), r.uniform(-1, 1), r.uniform(-1, 1)};
  const float length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) + 1e-6f;
  sh.nx = n[0] / length, sh.ny = n[1] / length, sh.nz = n[2] / length;
  sh.diffuse = r.uniform(0, 1);
  sh.peak = sh.diffuse + (r.coin(0.3) ? r.uniform(0, 5) : 0.0f);
  return sh;
}

// Lane by lane over the first `width` lanes (the rest are garbage, unread by the tree).
::testing::AssertionResult same_lanes(const f8& a, const f8& b, int width, const char* what) {
  for (int k = 0; k < width; ++k)
    if (!same_bits(a[k], b[k]))
      return ::testing::AssertionFailure() << what << " lane " << k << ": " << a[k] << " vs " << b[k];
  return ::testing::AssertionSuccess();
}

TEST(TreeImportance, AvxKernelGivesTheSseKernelsFloats) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2: the tree uses the SSE kernel alone";
  const auto& sse = dl::detail::tree_importance_sse;
  const auto& avx = dl::detail::tree_importance_avx2;
  Random r;
  int impossible = 0, inside = 0, positive = 0, saturated = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const WideNode node = random_node(r);
    const ImportancePoint sh = random_shading(r, node);
    const int w = node.width;
    f8 va{}, vb{};
    sse.importance(node, sh, va, nullptr);
    avx.importance(node, sh, vb, nullptr);
    ASSERT_TRUE(same_lanes(va, vb, w, "value")) << "trial " << trial;
    for (int k = 0; k < w; ++k) {
      impossible += va[k] < 0;
      positive += va[k] > 0 && va[k] < 3e38f;
      saturated += va[k] == __FLT_MAX__;
    }
    // The parts a caller finishes (cos^m emission, a lobe), and the finish.
    ImportanceParts a{}, b{};
    sse.importance(node, sh, va, &a);
    avx.importance(node, sh, vb, &b);
    for (const auto& [x, y, what] : {std::tuple{a.falloff, b.falloff, "falloff"}, {a.receive, b.receive, "receive"},
                                     {a.inv_distance, b.inv_distance, "inv_distance"}, {a.cos_b, b.cos_b, "cos_b"},
                                     {a.sin_b, b.sin_b, "sin_b"}, {a.near, b.near, "near"}})
      ASSERT_TRUE(same_lanes(x, y, w, what)) << "trial " << trial;
    for (int k = 0; k < w; ++k) {
      ASSERT_EQ(a.inside[k], b.inside[k]) << "trial " << trial << ", lane " << k;
      ASSERT_EQ(a.impossible[k], b.impossible[k]) << "trial " << trial << ", lane " << k;
      inside += a.inside[k] != 0;
    }
    f8 lobe{};
    for (int k = 0; k < w; ++k) lobe[k] = r.uniform(0, 3);
    sse.finish(node, a, lobe, va);
    avx.finish(node, b, lobe, vb);
    ASSERT_TRUE(same_lanes(va, vb, w, "finished value")) << "trial " << trial;
  }
  // Every path was taken.
  EXPECT_GT(impossible, 1000);
  EXPECT_GT(inside, 100);
  EXPECT_GT(positive, 10000);
  EXPECT_GT(saturated, 100);
}

TEST(TreeImportance, AvxChoiceGivesTheSseChoice) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2: the tree uses the SSE kernel alone";
  const auto& sse = dl::detail::tree_importance_sse;
  const auto& avx = dl::detail::tree_importance_avx2;
  Random r;
  int none_possible = 0, all_zero = 0;
  for (int trial = 0; trial < 50000; ++trial) {
    const int width = r.integer(1, dl::detail::kTreeWidth);
    const int kind = r.integer(0, 4);  // ordinary, all impossible, all zero, denormal, huge
    f8 importances{};
    for (int k = 0; k < dl::detail::kTreeWidth; ++k) {
      float v = r.coin(0.2) ? -1.0f : r.uniform(0, 100);
      if (kind == 1) v = -1.0f;
      if (kind == 2) v = r.coin(0.5) ? -1.0f : 0.0f;
      if (kind == 3) v = r.coin(0.5) ? 1e-40f : -1.0f;
      if (kind == 4) v = r.coin(0.5) ? __FLT_MAX__ : r.uniform(0, 1);
      importances[k] = k < width ? v : r.uniform(-5, 5);  // past the width: never read
    }
    LaneWeights wa, wb;
    sse.weights(importances, width, wa);
    avx.weights(importances, width, wb);
    ASSERT_TRUE(same_bits(wa.total, wb.total)) << "trial " << trial;
    ASSERT_TRUE(same_lanes(wa.w, wb.w, dl::detail::kTreeWidth, "weight")) << "trial " << trial;
    none_possible += kind == 1;
    all_zero += kind == 2;
    const double range = r.coin(0.5) ? 1.0 : double(r.uniform(1e-6f, 1));
    const double a = range * double(r.uniform(0, 1));
    LaneChoice ca, cb;
    sse.choose(importances, width, a, range, ca);
    avx.choose(importances, width, a, range, cb);
    ASSERT_EQ(ca.lane, cb.lane) << "trial " << trial;
    ASSERT_LT(ca.lane, width) << "trial " << trial;
    ASSERT_TRUE(same_bits(ca.weight, cb.weight) && same_bits(ca.before, cb.before) && same_bits(ca.total, cb.total))
        << "trial " << trial;
    ASSERT_GT(ca.weight, 0.0f) << "trial " << trial << ": a lane without a share was chosen";
  }
  EXPECT_GT(none_possible, 1000);
  EXPECT_GT(all_zero, 1000);
}

}  // namespace
