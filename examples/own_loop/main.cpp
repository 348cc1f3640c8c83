// own_loop: a renderer's own camera loop and shading code, calling libdirectlight's estimators
// for the direct light with a BSDF of its own, and printing a tiny ASCII image.
// Usage: own_loop SCENE.json [SAMPLES]
#include <directlight/directlight.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

// The application's own reflection: Lambertian with a checker texture over the material's albedo
// (one Bsdf per hit, on the stack). It implements only eval(); the library's defaults of sample()
// and pdf() (the cosine-weighted hemisphere) serve MIS.
class CheckerLambert final : public dl::Bsdf {
 public:
  CheckerLambert(const dl::Material& m, const glm::vec3& p) {
    const int cell = static_cast<int>(std::floor(4 * p.x) + std::floor(4 * p.y) + std::floor(4 * p.z));
    albedo_ = m.albedo * (cell % 2 ? 1.0f : 0.4f);
  }
  glm::vec3 eval(const glm::vec3&, const glm::vec3&, const glm::vec3&) const override {
    return albedo_ * 0.31830988f;  // 1 / pi
  }

 private:
  glm::vec3 albedo_;
};

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: own_loop SCENE.json [SAMPLES]\n");
    return 2;
  }
  const int samples = argc > 2 ? std::atoi(argv[2]) : 16;
  try {
    const dl::Scene scene(dl::load_scene(argv[1]));
    dl::EstimatorOptions options;  // the defaults: mode auto, the light tree, the false-zero guard
    options.mis = true;            // with one sample of the BSDF beside each light sample
    const dl::DirectLighting direct(scene, options);

    // The scene camera (camera.h, the library's pinhole) on 32 x 16 characters. A character is
    // about twice as tall as wide, so the camera's image is 32 x 32 square pixels and a character
    // row covers two of its rows: the picture is framed as dlrender frames a square image.
    dl::Camera cam = scene.camera();
    const int w = 32, h = 16;
    cam.resolution = {w, 2 * h};
    const dl::PinholeCamera camera(cam);
    const char* ramp = " .:-=+*#%@";
    std::uint64_t shadow_rays = 0;
    dl::Sampler sampler(dl::SamplerType::Sobol, 1);  // stratified numbers, one per dimension
    double total = 0;
    for (int y = 0; y < h; ++y) {
      std::string row;
      for (int x = 0; x < w; ++x) {
        glm::vec3 sum(0.0f);
        for (int s = 0; s < samples; ++s) {
          sampler.start_pixel_sample(std::uint64_t(y) * w + x, static_cast<std::uint32_t>(s));
          const glm::vec2 jitter = sampler.get2d();  // the first dimension: the pixel position
          const glm::vec3 dir = camera.direction(x + jitter.x, 2.0f * (y + jitter.y));
          const auto hit = scene.intersect(dl::Ray{camera.origin(), dir});
          if (!hit) continue;
          // The application's shading: it decides what a surface is, the library lights it.
          dl::ShadingPoint sp;
          sp.point = hit->point;
          sp.normal = glm::dot(hit->normal, dir) < 0 ? hit->normal : -hit->normal;
          sp.wo = -dir;
          const CheckerLambert bsdf(*hit->material, hit->point);
          sp.bsdf = &bsdf;
          sum += scene.emitted(*hit, dir) + direct.estimate(sp, sampler, shadow_rays);
        }
        const float v = (sum.x + sum.y + sum.z) / (3.0f * samples);
        total += v;
        const float tone = 1.0f - std::exp(-5.0f * v);  // an exposure curve for the character ramp
        row += ramp[std::min(9, static_cast<int>(tone * 10.0f))];
      }
      std::printf("%s\n", row.c_str());
    }
    std::printf("own_loop: %d luminaires, %llu shadow rays, mean radiance %.4f\n",
                static_cast<int>(scene.lights().size()), static_cast<unsigned long long>(shadow_rays),
                total / (w * h));
    return total > 0 ? 0 : 1;
  } catch (const dl::Error& e) {
    std::fprintf(stderr, "own_loop: %s\n", e.what());
    return 1;
  }
}
