// The cost of choosing alpha at one shading point, per strategy: DirectLighting::alphas on the
// first hits of 4096 camera rays of a paper scene (cornell32: 32 luminaires; sunroom: 5 and the
// sun). One iteration is one shading point, so Time and CPU are ns per shading point; divide by
// the luminaire count for ns per luminaire. `fitted/estimate-only` has the start parameters
// (only the estimate feature's exponent is nonzero); `fitted/all` has every exponent nonzero,
// so every feature is computed. BM_Sample is one sample() call per iteration: the choice a render
// makes per sample (for `tree`, one descent; BM_Alphas asks it for every luminaire's pmf).
//
//   build/release/bench/alpha_bench [--benchmark_repetitions=5 ...]

#include <directlight/camera.h>
#include <directlight/direct_lighting.h>
#include <directlight/rng.h>
#include <directlight/scene.h>
#include <directlight/scene_loader.h>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace {

struct Points {
  std::unique_ptr<dl::Scene> scene;
  std::vector<dl::ShadingPoint> points;
  std::vector<dl::PhongBsdf> bsdfs;  // the points' (reserved: the points refer to them)
};

// Shading points where camera rays through random image positions first hit the scene.
Points shading_points(const std::string& file) {
  Points p;
  const dl::SceneDescription d = dl::load_scene(std::string(DL_SOURCE_DIR) + "/scenes/" + file);
  p.scene = std::make_unique<dl::Scene>(d);
  const dl::PinholeCamera camera(d.camera);
  dl::Rng rng(99, 1);
  p.bsdfs.reserve(4096);
  while (p.points.size() < 4096) {
    const glm::vec2 s = rng.uniform2() * glm::vec2(camera.width(), camera.height());
    const glm::vec3 dir = camera.direction(s.x, s.y);
    const auto hit = p.scene->intersect(dl::Ray{camera.origin(), dir});
    if (!hit) continue;
    dl::ShadingPoint sp;
    sp.point = hit->point;
    sp.normal = glm::dot(hit->normal, dir) <= 0.0f ? hit->normal : -hit->normal;
    sp.wo = -dir;
    sp.bsdf = &p.bsdfs.emplace_back(*hit->material);
    p.points.push_back(sp);
  }
  return p;
}

void bench_alphas(benchmark::State& state, const Points& p, dl::EstimatorOptions options) {
  const dl::DirectLighting direct(*p.scene, options);
  std::vector<float> alpha(p.scene->lights().size());
  dl::Rng rng(7, 3);
  std::size_t k = 0;
  for (auto _ : state) {
    direct.alphas(p.points[k++ & 4095], alpha);
    benchmark::DoNotOptimize(alpha.data());
  }
}

// One luminaire choice per iteration, as the union does per sample: the cost a render pays.
void bench_sample(benchmark::State& state, const Points& p, dl::EstimatorOptions options) {
  const dl::DirectLighting direct(*p.scene, options);
  const dl::LightSampler& sampler = direct.light_sampler();
  dl::Rng rng(7, 3);
  std::size_t k = 0;
  for (auto _ : state) {
    const auto chosen = sampler.sample(dl::DirectLighting::context(p.points[k++ & 4095]), rng.uniform());
    benchmark::DoNotOptimize(chosen);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> files = {"cornell32.json", "sunroom.json"};
  std::vector<Points> scenes;
  for (const auto& f : files) scenes.push_back(shading_points(f));

  struct Variant {
    std::string name;
    dl::AlphaStrategy alpha;
    dl::AlphaModel model;
  };
  dl::AlphaModel all;
  all.theta = {0.8, 0.1, -0.5, 0.3, 0.2, 0.4, 0.5, 0.05};
  const std::vector<Variant> variants = {
      {"uniform", dl::AlphaStrategy::Uniform, {}},
      {"power", dl::AlphaStrategy::Power, {}},
      {"estimate", dl::AlphaStrategy::Estimate, {}},
      {"fitted/estimate-only", dl::AlphaStrategy::Fitted, {}},
      {"fitted/all", dl::AlphaStrategy::Fitted, all},
      {"tree", dl::AlphaStrategy::Tree, {}}};
  for (std::size_t s = 0; s < scenes.size(); ++s)
    for (const Variant& v : variants) {
      dl::EstimatorOptions o;
      o.mode = dl::EstimatorMode::Union;  // auto would be per-light on the few-luminaire scenes
      o.alpha = v.alpha;
      o.model = v.model;
      const Points& p = scenes[s];
      benchmark::RegisterBenchmark(("BM_Alphas/" + files[s] + "/" + v.name).c_str(),
                                   [&p, o](benchmark::State& st) { bench_alphas(st, p, o); });
      benchmark::RegisterBenchmark(("BM_Sample/" + files[s] + "/" + v.name).c_str(),
                                   [&p, o](benchmark::State& st) { bench_sample(st, p, o); });
    }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
}
