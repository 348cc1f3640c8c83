// The cost of choosing a luminaire, per strategy and luminaire count: LightSampler::sample at
// 4096 points of a room under a ceiling grid of N triangles (a quarter of them facing away), and
// the light tree's build. One iteration of BM_Sample is one choice (ns per sample); one of
// BM_TreeBuild/N/T is one build of the tree over N triangles on T threads (a task arena of T).
//
//   build/release/bench/light_sampler_bench [--benchmark_filter=TreeBuild ...]

#include <directlight/light_sampler.h>
#include <directlight/luminaire.h>
#include <directlight/rng.h>

#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <map>
#include <vector>

namespace {

// N triangles in a square grid over [-2, 2]^2 at y = 2, every fourth row facing up, with
// radiance varying over the grid.
dl::LightSet ceiling(int n) {
  std::vector<dl::LuminaireShape> shapes;
  const int side = static_cast<int>(std::ceil(std::sqrt(n / 2.0)));
  const float size = 4.0f / side;
  for (int k = 0; shapes.size() < static_cast<std::size_t>(n); ++k) {
    const int i = k % side, j = k / side;
    const glm::vec3 c(-2.0f + size * i, 2.0f, -2.0f + size * j);
    const glm::vec3 a(0.8f * size, 0, 0), b(0, 0, 0.8f * size);
    for (int half = 0; half < 2 && shapes.size() < static_cast<std::size_t>(n); ++half) {
      dl::TriangleLuminaire t;
      const bool up = j % 4 == 1;
      t.p0 = half ? c + a + b : c;
      t.e1 = (half ? -a : a) * 1.0f;
      t.e2 = (half ? -b : b) * 1.0f;
      if (up) std::swap(t.e1, t.e2);
      t.normal = glm::normalize(glm::cross(t.e1, t.e2));
      t.area = 0.5f * glm::length(glm::cross(t.e1, t.e2));
      t.emission.radiance = glm::vec3(1.0f + 9.0f * static_cast<float>((i * 7 + j * 13) % 10) / 9.0f);
      shapes.emplace_back(t);
    }
  }
  return dl::LightSet(std::move(shapes), {});
}

const dl::LightSet& lights(int n) {
  static std::map<int, dl::LightSet> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, ceiling(n)).first;
  return it->second;
}

std::vector<dl::LightSampleContext> contexts() {
  static const dl::Material white{"white", glm::vec3(0.7f), glm::vec3(0.0f), 0.0f};
  static const dl::PhongBsdf white_bsdf(white);
  std::vector<dl::LightSampleContext> out;
  dl::Rng rng(5, 1);
  for (int k = 0; k < 4096; ++k) {
    dl::LightSampleContext ctx;
    ctx.p = glm::vec3(-2.0f + 4.0f * rng.uniform(), 1.9f * rng.uniform(), -2.0f + 4.0f * rng.uniform());
    const float z = 1.0f - 2.0f * rng.uniform(), phi = 6.2831853f * rng.uniform();
    const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    ctx.n = {r * std::cos(phi), z, r * std::sin(phi)};
    ctx.wo = ctx.n;
    ctx.bsdf = &white_bsdf;
    out.push_back(ctx);
  }
  return out;
}

void BM_Sample(benchmark::State& state, dl::AlphaStrategy strategy) {
  const dl::LightSet& set = lights(static_cast<int>(state.range(0)));
  dl::LightSamplerOptions o;
  o.strategy = strategy;
  const auto sampler = dl::create_light_sampler(set, o);
  const auto points = contexts();
  dl::Rng rng(9, 2);
  std::size_t k = 0;
  for (auto _ : state) {
    auto chosen = sampler->sample(points[k++ & 4095], rng.uniform());
    benchmark::DoNotOptimize(chosen);
  }
}

void BM_TreeBuild(benchmark::State& state) {
  const dl::LightSet& set = lights(static_cast<int>(state.range(0)));
  dl::LightSamplerOptions o;
  o.strategy = dl::AlphaStrategy::Tree;
  tbb::task_arena arena(static_cast<int>(state.range(1)));
  for (auto _ : state) {
    auto tree = arena.execute([&] { return dl::create_light_sampler(set, o); });
    benchmark::DoNotOptimize(tree);
  }
}

}  // namespace

BENCHMARK_CAPTURE(BM_Sample, uniform, dl::AlphaStrategy::Uniform)->RangeMultiplier(4)->Range(64, 65536);
BENCHMARK_CAPTURE(BM_Sample, power, dl::AlphaStrategy::Power)->RangeMultiplier(4)->Range(64, 65536);
BENCHMARK_CAPTURE(BM_Sample, estimate, dl::AlphaStrategy::Estimate)->RangeMultiplier(4)->Range(64, 65536);
BENCHMARK_CAPTURE(BM_Sample, tree, dl::AlphaStrategy::Tree)->Arg(16)->RangeMultiplier(4)->Range(64, 65536);
BENCHMARK(BM_TreeBuild)->ArgsProduct({benchmark::CreateRange(64, 1 << 20, 16), {1, 2}})->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
