// ray_rate: the raw Embree ray rate of a scene, the ceiling for dlrender's rays per second.
//
//   ray_rate SCENE [--spp N] [--repeat R] [--seed S] [--json OUT]
//
// Per pixel, N samples; per sample one pinhole camera ray (the convention of dl::render: a
// uniformly jittered position in the pixel, right = forward x up, row 0 at the top) and, when it
// hits, one shadow ray (Scene::occluded) towards a point of a uniformly chosen luminaire drawn by
// LightSet::sample with the cheapest densities (area on triangles and spheres). No alpha, no BRDF,
// no accumulation: what dlrender adds on top of this is the cost of light selection and shading.
// It runs single-threaded and then on 2 threads (std::thread, rows handed out by an atomic counter)
// and prints the best of R timings of each. Scene construction (the BVH build) is not timed, as
// dlrender's render_seconds does not time it either.

#include <directlight/directlight.h>

#include <glm/glm.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

struct Counts {
  std::uint64_t camera = 0, shadow = 0, occluded = 0;
};

// One row of the image: camera rays and their shadow rays.
void trace_row(const dl::Scene& scene, const dl::PinholeCamera& cam, int y, int spp, std::uint64_t seed,
               Counts& counts) {
  // The cheapest densities: the loop measures the rays, not the sampling math.
  const dl::LightSet lights =
      scene.lights().with_densities({dl::TriangleSampling::Area, dl::SphereSampling::Area});
  const auto n_lights = lights.size();
  for (int x = 0; x < cam.width(); ++x) {
    const std::uint64_t pixel = std::uint64_t(y) * std::uint64_t(cam.width()) + std::uint64_t(x);
    for (int k = 0; k < spp; ++k) {
      dl::Rng rng = dl::Rng::for_sample(seed, pixel, static_cast<std::uint64_t>(k));
      const glm::vec2 jitter = rng.uniform2();
      const glm::vec3 dir =
          cam.direction(static_cast<float>(x) + jitter.x, static_cast<float>(y) + jitter.y);
      ++counts.camera;
      const auto hit = scene.intersect(dl::Ray{cam.origin(), dir});
      if (!hit || n_lights == 0) continue;
      const glm::vec3 n = glm::dot(hit->normal, dir) <= 0.0f ? hit->normal : -hit->normal;
      const auto i = std::min<std::size_t>(
          static_cast<std::size_t>(rng.uniform() * static_cast<float>(n_lights)), n_lights - 1);
      const dl::LightSample s = lights.sample(i, hit->point, n, rng.uniform2());
      if (!(s.pdf > 0.0f)) continue;  // carries nothing: dlrender casts no ray for it either
      const dl::Ray shadow = std::isinf(s.distance)
                                 ? dl::Scene::spawn(hit->point, n, s.wi)
                                 : dl::Scene::spawn_to(hit->point, n, s.point, s.normal);
      ++counts.shadow;
      if (scene.occluded(shadow)) ++counts.occluded;
    }
  }
}

struct Result {
  int threads = 0;
  Counts counts;
  double seconds = 0.0;
  double rays_per_second() const {
    return static_cast<double>(counts.camera + counts.shadow) / std::max(seconds, 1e-9);
  }
};

Result run(const dl::Scene& scene, const dl::PinholeCamera& cam, int spp, std::uint64_t seed, int threads) {
  std::atomic<int> next_row{0};
  std::vector<Counts> per_thread(static_cast<std::size_t>(threads));
  const auto start = std::chrono::steady_clock::now();
  auto work = [&](int t) {
    Counts& c = per_thread[static_cast<std::size_t>(t)];
    for (int y = next_row++; y < cam.height(); y = next_row++) trace_row(scene, cam, y, spp, seed, c);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  Result r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.threads = threads;
  for (const Counts& c : per_thread) {
    r.counts.camera += c.camera;
    r.counts.shadow += c.shadow;
    r.counts.occluded += c.occluded;
  }
  return r;
}

[[noreturn]] void usage(const char* msg) {
  std::fprintf(stderr,
               "ray_rate: %s\nusage: ray_rate SCENE [--spp N] [--repeat R] [--seed S] [--json OUT]\n",
               msg);
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_file, json_out;
  int spp = 16, repeat = 3;
  std::uint64_t seed = 1;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&]() -> std::string {
      if (a + 1 >= argc) usage((arg + " needs a value").c_str());
      return argv[++a];
    };
    try {
      if (arg == "--spp") spp = std::stoi(value());
      else if (arg == "--repeat") repeat = std::stoi(value());
      else if (arg == "--seed") seed = std::stoull(value());
      else if (arg == "--json") json_out = value();
      else if (arg == "-h" || arg == "--help") usage("measures the raw ray rate of a scene");
      else if (!arg.empty() && arg[0] == '-') usage(("unknown option " + arg).c_str());
      else if (scene_file.empty()) scene_file = arg;
      else usage("only one scene");
    } catch (const std::logic_error&) {
      usage(("bad value for " + arg).c_str());
    }
  }
  if (scene_file.empty()) usage("no scene");
  if (spp < 1 || repeat < 1) usage("--spp and --repeat must be >= 1");

  try {
    const dl::SceneDescription description = dl::load_scene(scene_file);
    const double frame = description.animation ? description.animation->first_frame : 1;
    const dl::Scene scene(dl::at_frame(description, frame));
    const dl::PinholeCamera cam(scene.camera());
    std::printf("%s: %d x %d, %d spp, %zu luminaires, %zu triangles, %zu spheres\n",
                scene_file.c_str(), cam.width(), cam.height(), spp, scene.lights().size(),
                scene.triangle_count(), scene.sphere_count());

    std::vector<Result> best;
    for (int threads : {1, 2}) {
      Result b;
      for (int r = 0; r < repeat; ++r) {
        const Result res = run(scene, cam, spp, seed, threads);
        if (r == 0 || res.seconds < b.seconds) b = res;
      }
      std::printf("threads %d: %llu camera + %llu shadow rays (%.1f%% occluded) in %.3f s: "
                  "%.0f rays/s\n",
                  threads, static_cast<unsigned long long>(b.counts.camera),
                  static_cast<unsigned long long>(b.counts.shadow),
                  b.counts.shadow ? 100.0 * static_cast<double>(b.counts.occluded) /
                                        static_cast<double>(b.counts.shadow)
                                  : 0.0,
                  b.seconds, b.rays_per_second());
      best.push_back(b);
    }

    if (!json_out.empty()) {
      std::ofstream f(json_out);
      std::string name;  // the path as a JSON string
      for (const char c : scene_file) {
        if (c == '"' || c == '\\') name += '\\';
        name += c;
      }
      f << "{\"scene\": \"" << name << "\", \"width\": " << cam.width()
        << ", \"height\": " << cam.height() << ", \"spp\": " << spp << ", \"runs\": [";
      for (std::size_t i = 0; i < best.size(); ++i) {
        const Result& b = best[i];
        f << (i ? ", " : "") << "{\"threads\": " << b.threads
          << ", \"camera_rays\": " << b.counts.camera << ", \"shadow_rays\": " << b.counts.shadow
          << ", \"seconds\": " << b.seconds << ", \"rays_per_second\": " << b.rays_per_second()
          << "}";
      }
      f << "]}\n";
      if (!f.flush()) {
        std::fprintf(stderr, "ray_rate: cannot write %s\n", json_out.c_str());
        return 1;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ray_rate: %s\n", e.what());
    return 1;
  }
  return 0;
}
