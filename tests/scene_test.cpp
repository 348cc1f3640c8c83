// The Embree scene: closest hits and occlusion, and rays spawned from hit points that neither hit
// their own surface nor leak through touching surfaces, at scene scales from 1e-3 to 1e4.

#include <directlight/error.h>
#include <directlight/rng.h>
#include <directlight/scene.h>

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace {

using dl::Scene;

// A closed cube [c - s/2, c + s/2]^3 as six quads (two triangles each; face = primitive / 2).
dl::TriangleMesh cube(const glm::vec3& c, float s) {
  dl::TriangleMesh m;
  m.name = "cube";
  const float h = 0.5f * s;
  for (int k = 0; k < 8; ++k)
    m.positions.push_back(c + glm::vec3(k & 1 ? h : -h, k & 2 ? h : -h, k & 4 ? h : -h));
  const unsigned faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                                {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& f : faces) {
    m.indices.push_back({f[0], f[1], f[2]});
    m.indices.push_back({f[0], f[2], f[3]});
  }
  return m;
}

glm::vec3 uniform_sphere(glm::vec2 u) {
  const float z = 1.0f - 2.0f * u.x;
  const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
  const float phi = 6.2831853f * u.y;
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// A direction on n's side of the plane.
glm::vec3 hemisphere(const glm::vec3& n, dl::Rng& rng) {
  glm::vec3 d = uniform_sphere(rng.uniform2());
  return glm::dot(d, n) < 0 ? -d : d;
}

constexpr int kTries = 10000;
const float kScales[] = {1e-3f, 1e-2f, 1e-1f, 1.0f, 1e1f, 1e2f, 1e3f, 1e4f};

TEST(Scene, ClosestHitAndOcclusion) {
  dl::SceneDescription d;
  d.meshes.push_back(cube(glm::vec3(0), 2.0f));
  dl::Sphere s;
  s.center = glm::vec3(0.0f, 0.0f, 0.0f);
  s.radius = 0.25f;
  d.spheres.push_back(s);
  const Scene scene(d);
  EXPECT_EQ(scene.triangle_count(), 12u);
  EXPECT_EQ(scene.sphere_count(), 1u);

  auto hit = scene.intersect(dl::Ray{{0.0f, 0.0f, 0.9f}, {0.0f, 0.0f, -1.0f}});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 0.65f, 1e-5f);
  EXPECT_NEAR(hit->point.z, 0.25f, 1e-6f);
  EXPECT_NEAR(hit->normal.z, 1.0f, 1e-6f);
  EXPECT_EQ(hit->geometry, 1u);  // meshes first, then spheres

  hit = scene.intersect(dl::Ray{{0.5f, 0.5f, 0.0f}, {1.0f, 0.0f, 0.0f}});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 0.5f, 1e-5f);
  EXPECT_NEAR(std::abs(hit->normal.x), 1.0f, 1e-6f);

  EXPECT_TRUE(scene.occluded(dl::Ray{{0.0f, 0.0f, 0.9f}, {0.0f, 0.0f, -1.0f}, 1.0f}));
  EXPECT_FALSE(scene.occluded(dl::Ray{{0.0f, 0.0f, 0.9f}, {0.0f, 0.0f, -1.0f}, 0.5f}));
  EXPECT_FALSE(scene.intersect(dl::Ray{{0.0f, 0.0f, 5.0f}, {0.0f, 0.0f, 1.0f}}));
}

// A hit hands out its material's reflection, built once by the Scene: the same BSDF as one made
// from the material, and the default material's for a shape without one.
TEST(Scene, HitsCarryTheirMaterialsBsdf) {
  dl::SceneDescription d;
  dl::Material glossy;
  glossy.albedo = glm::vec3(0.2f, 0.4f, 0.6f);
  glossy.specular = glm::vec3(0.3f);
  glossy.exponent = 20.0f;
  d.materials.push_back(glossy);
  d.meshes.push_back(cube(glm::vec3(0), 2.0f));
  d.meshes.back().material = 0;
  dl::Sphere s;
  s.center = glm::vec3(0.0f);
  s.radius = 0.25f;  // no material: the default
  d.spheres.push_back(s);
  const Scene scene(d);
  const glm::vec3 n(0.0f, 0.0f, 1.0f), wo = glm::normalize(glm::vec3(0.3f, 0.0f, 1.0f));
  const glm::vec3 wi = glm::normalize(glm::vec3(-0.3f, 0.1f, 1.0f));
  for (const dl::Ray& ray : {dl::Ray{{0.5f, 0.5f, 0.0f}, {1.0f, 0.0f, 0.0f}},
                             dl::Ray{{0.0f, 0.0f, 0.9f}, {0.0f, 0.0f, -1.0f}}}) {
    const auto hit = scene.intersect(ray);
    ASSERT_TRUE(hit);
    ASSERT_NE(hit->bsdf, nullptr);
    const dl::PhongBsdf own(*hit->material);
    EXPECT_EQ(hit->bsdf->eval(n, wi, wo), own.eval(n, wi, wo));
    EXPECT_EQ(hit->bsdf->pdf(n, wi, wo), own.pdf(n, wi, wo));
    EXPECT_EQ(hit->bsdf->bound()->specular, own.bound()->specular);
  }
  EXPECT_GT(scene.intersect(dl::Ray{{0.5f, 0.5f, 0.0f}, {1.0f, 0.0f, 0.0f}})->bsdf->bound()->specular, 0.0f);
  EXPECT_EQ(scene.intersect(dl::Ray{{0.0f, 0.0f, 0.9f}, {0.0f, 0.0f, -1.0f}})->bsdf->bound()->specular, 0.0f);
}

TEST(Scene, MirroredTransformKeepsTheFront) {
  dl::SceneDescription d;
  dl::TriangleMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};  // front: +z
  m.indices = {{0, 1, 2}};
  m.emission.radiance = glm::vec3(1.0f);
  m.transform.scale = {-1.0f, 1.0f, 1.0f};
  d.meshes.push_back(m);
  const Scene scene(d);
  ASSERT_EQ(scene.lights().size(), 1u);
  const auto& t = std::get<dl::TriangleLuminaire>(scene.lights()[0]);
  EXPECT_NEAR(t.normal.z, 1.0f, 1e-6f);
  auto hit = scene.intersect(dl::Ray{{-0.2f, 0.2f, 1.0f}, {0.0f, 0.0f, -1.0f}});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->normal.z, 1.0f, 1e-6f);
  EXPECT_GT(scene.emitted(*hit, glm::vec3(0, 0, -1)).x, 0.0f);
}

// Hit points on the inside of a closed cube: rays spawned into the cube always hit another face
// (never their own face, never out through an edge), and shadow rays between two faces are never
// blocked (the cube is convex and empty).
TEST(Scene, NoSelfHitsOrLeaksInAClosedCube) {
  for (float scale : kScales) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    const glm::vec3 centre = scale * glm::vec3(0.37f, -0.61f, 0.23f);
    dl::SceneDescription d;
    d.meshes.push_back(cube(centre, scale));
    const Scene scene(d);
    dl::Rng rng(static_cast<std::uint64_t>(std::log10(scale) + 10), 7);
    int self_hits = 0, leaks = 0, blocked = 0;
    for (int i = 0; i < kTries; ++i) {
      const glm::vec3 from = centre + 0.4f * scale * (2.0f * glm::vec3(rng.uniform(), rng.uniform(), rng.uniform()) - 1.0f);
      const auto a = scene.intersect(dl::Ray{from, uniform_sphere(rng.uniform2())});
      const auto b = scene.intersect(dl::Ray{from, uniform_sphere(rng.uniform2())});
      ASSERT_TRUE(a && b);
      const glm::vec3 na = glm::dot(a->normal, from - a->point) > 0 ? a->normal : -a->normal;
      const glm::vec3 nb = glm::dot(b->normal, from - b->point) > 0 ? b->normal : -b->normal;

      const auto again = scene.intersect(Scene::spawn(a->point, na, hemisphere(na, rng)));
      if (!again) ++leaks;
      else if (again->primitive / 2 == a->primitive / 2) ++self_hits;

      if (a->primitive / 2 != b->primitive / 2 &&
          scene.occluded(Scene::spawn_to(a->point, na, b->point, nb)))
        ++blocked;
    }
    EXPECT_EQ(self_hits, 0);
    EXPECT_EQ(leaks, 0);
    EXPECT_EQ(blocked, 0);
  }
}

// Hit points on a sphere inside a cube: rays leaving it outward never hit the sphere again, and
// shadow rays from it to the cube's faces in front of it are never blocked.
TEST(Scene, NoSelfHitsOnSpheres) {
  for (float scale : kScales) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    const glm::vec3 centre = scale * glm::vec3(-0.29f, 0.44f, 0.71f);
    dl::SceneDescription d;
    d.meshes.push_back(cube(centre, 4.0f * scale));
    dl::Sphere s;
    s.center = centre;
    s.radius = 0.5f * scale;
    d.spheres.push_back(s);
    const Scene scene(d);
    const std::uint32_t sphere_id = 1;
    dl::Rng rng(static_cast<std::uint64_t>(std::log10(scale) + 20), 11);
    int self_hits = 0, blocked = 0, misses = 0;
    for (int i = 0; i < kTries; ++i) {
      // A real hit point on the sphere, from a camera-like ray from outside it.
      const glm::vec3 from = centre + 1.5f * scale * uniform_sphere(rng.uniform2());
      const glm::vec3 aim = centre + 0.45f * scale * uniform_sphere(rng.uniform2());
      const auto hit = scene.intersect(dl::Ray{from, glm::normalize(aim - from)});
      if (!hit || hit->geometry != sphere_id) {
        ++misses;
        continue;
      }
      const glm::vec3 out = hemisphere(hit->normal, rng);
      const auto again = scene.intersect(Scene::spawn(hit->point, hit->normal, out));
      if (!again || again->geometry == sphere_id) ++self_hits;

      const auto wall = scene.intersect(dl::Ray{centre, out});
      ASSERT_TRUE(wall);
      if (glm::dot(wall->point - hit->point, hit->normal) > 0 &&
          scene.occluded(Scene::spawn_to(hit->point, hit->normal, wall->point, -wall->normal)))
        ++blocked;
    }
    EXPECT_EQ(misses, 0);
    EXPECT_EQ(self_hits, 0);
    EXPECT_EQ(blocked, 0);
  }
}

}  // namespace

namespace {

// The stream API answers every ray exactly as the one-ray calls do: rays from inside and outside
// a cube holding a sphere, in random directions, some with a finite tmax, coherent or not, in
// spans longer than one stream call.
TEST(Scene, RaysInBatchesAnswerAsOneAtATime) {
  dl::SceneDescription d;
  d.meshes.push_back(cube(glm::vec3(0), 2.0f));
  dl::Sphere s;
  s.radius = 0.4f;
  d.spheres.push_back(s);
  const Scene scene(d);
  dl::Rng rng(3, 9);
  std::vector<dl::Ray> rays(203);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const glm::vec3 o = 3.0f * (glm::vec3(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5f);
    rays[i] = {o, uniform_sphere(rng.uniform2()), i % 3 == 0 ? 0.5f : INFINITY};
  }
  for (bool coherent : {false, true}) {
    std::vector<std::optional<dl::SurfaceHit>> hits(rays.size());
    auto blocked = std::make_unique<bool[]>(rays.size());
    scene.intersect(rays, hits, coherent);
    scene.occluded(rays, std::span<bool>(blocked.get(), rays.size()), coherent);
    int hit_count = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const auto one = scene.intersect(rays[i]);
      ASSERT_EQ(bool(one), bool(hits[i])) << "ray " << i;
      EXPECT_EQ(scene.occluded(rays[i]), blocked[i]) << "ray " << i;
      EXPECT_EQ(bool(one), blocked[i]) << "ray " << i << ": a hit before tmax is an occlusion";
      if (!one) continue;
      ++hit_count;
      EXPECT_EQ(one->t, hits[i]->t);
      EXPECT_EQ(one->point, hits[i]->point);
      EXPECT_EQ(one->normal, hits[i]->normal);
      EXPECT_EQ(one->geometry, hits[i]->geometry);
      EXPECT_EQ(one->primitive, hits[i]->primitive);
    }
    EXPECT_GT(hit_count, 40);
    EXPECT_LT(hit_count, 203);  // some rays stop short (tmax 0.5)
  }
}

// ---------------------------------------------------------------------------------------------
// What cannot be traced is refused when the Scene is built (issue 15: Embree aborted on a quad
// scaled by 1e20; a sun of 1e35 gave Inf pixels)

// Scene(d) throws a dl::Error whose message contains `part`.
::testing::AssertionResult BuildFails(const dl::SceneDescription& d, const std::string& part) {
  try {
    const Scene scene(d);
    return ::testing::AssertionFailure() << "the scene was built";
  } catch (const dl::Error& e) {
    if (std::string(e.what()).find(part) == std::string::npos)
      return ::testing::AssertionFailure() << "message \"" << e.what() << "\" lacks \"" << part << "\"";
    return ::testing::AssertionSuccess();
  }
}

TEST(Scene, GeometryBeyondTheTraceableBoundIsRefusedNamingTheShape) {
  dl::SceneDescription d;
  d.source = "big.json";
  d.meshes.push_back(cube(glm::vec3(0), 2.0f));
  d.meshes[0].name = "lamp";
  d.meshes[0].transform.scale = glm::vec3(1e20f);
  EXPECT_TRUE(BuildFails(d, "big.json: shape 'lamp': a vertex lies at"));
  // Ordinary scenes, and large ones well inside the bound, are built.
  d.meshes[0].transform.scale = glm::vec3(1e16f);
  EXPECT_NO_THROW(Scene{d});
  d.meshes[0].transform.scale = glm::vec3(1.0f);
  EXPECT_NO_THROW(Scene{d});

  dl::Sphere s;
  s.center = glm::vec3(0.0f);
  s.radius = 1e19f;
  d.spheres.push_back(s);
  EXPECT_TRUE(BuildFails(d, "spheres[0] (unnamed): the sphere at"));
}

TEST(Scene, EmittedPowerThatOverflowsIsRefused) {
  // Radiance within its bound over an area of 1e32 m^2: a power of 1e47 W.
  dl::SceneDescription d;
  d.meshes.push_back(cube(glm::vec3(0), 1e16f));
  d.meshes[0].emission.radiance = glm::vec3(1e15f);
  EXPECT_TRUE(BuildFails(d, "shape 'cube': its emitted power"));
  // Each triangle's power fits a float (1.6e33 W), their sum is beyond the samplers' bound.
  d.meshes[0] = cube(glm::vec3(0), 1e9f);
  d.meshes[0].emission.radiance = glm::vec3(1e15f);
  EXPECT_TRUE(BuildFails(d, "total emitted power exceeds"));
  d.meshes[0].emission.radiance = glm::vec3(1e3f);  // 2e22 W
  EXPECT_NO_THROW(Scene{d});
}

TEST(Scene, SunRadianceThatOverflowsIsRefused) {
  dl::SceneDescription d;
  d.meshes.push_back(cube(glm::vec3(0), 2.0f));
  d.sun = dl::Sun{};
  d.sun->irradiance = glm::vec3(1e35f);
  EXPECT_TRUE(BuildFails(d, "sun.irradiance"));
  d.sun->irradiance = glm::vec3(1000.0f);
  d.sun->angular_diameter = 1e-20f;  // sin^2 of the half angle underflows: NaN pixels
  EXPECT_TRUE(BuildFails(d, "sun.angular_diameter"));
  d.sun->angular_diameter = 0.53f;
  EXPECT_NO_THROW(Scene{d});
}

}  // namespace
