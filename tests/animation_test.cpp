// dl::at_frame: every track target, linear interpolation between keys at fractional frames, values
// held constant outside the keys, and scenes without animation returned unchanged; glTF node
// animations (NodeAnimation, evaluated at glTF time (frame - first) / fps) and dl::frame_range.
// The glTF import of node animations is tested in import_test.

#include <directlight/animation.h>
#include <directlight/error.h>
#include <directlight/scene_loader.h>

#include <gtest/gtest.h>

#include <glm/glm.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace fs = std::filesystem;
using ::testing::AssertionFailure;
using ::testing::AssertionResult;
using ::testing::AssertionSuccess;
using Target = dl::Track::Target;

AssertionResult Near(const glm::vec3& actual, const glm::vec3& expected, float tol = 1e-5f) {
  for (int c = 0; c < 3; ++c)
    if (!(std::abs(actual[c] - expected[c]) <= tol))
      return AssertionFailure() << "(" << actual.x << ", " << actual.y << ", " << actual.z
                                << ") != (" << expected.x << ", " << expected.y << ", "
                                << expected.z << ") within " << tol;
  return AssertionSuccess();
}

dl::Track track(Target target, std::vector<std::pair<double, glm::vec3>> keys, std::string shape = "") {
  dl::Track t;
  t.target = target;
  t.shape = std::move(shape);
  for (const auto& [frame, value] : keys) {
    t.frames.push_back(frame);
    t.values.push_back(value);
  }
  return t;
}

dl::TriangleMesh triangle(const std::string& name) {
  dl::TriangleMesh m;
  m.name = name;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.indices = {{0, 1, 2}};
  return m;
}

// A scene with meshes "lamp" (emissive, rotated and scaled) and "wall", a sphere "ball" and a sun.
dl::SceneDescription base_scene() {
  dl::SceneDescription s;
  s.source = "test";
  dl::TriangleMesh lamp = triangle("lamp");
  lamp.emission.radiance = {10, 8, 6};
  lamp.emission.exponent = 2;
  lamp.emission.two_sided = true;
  lamp.transform.rotate_axis = {1, 0, 0};
  lamp.transform.rotate_degrees = 30;
  lamp.transform.scale = {2, 2, 2};
  lamp.transform.translate = {0, 5, 0};
  s.meshes.push_back(lamp);
  s.meshes.push_back(triangle("wall"));
  dl::Sphere ball;
  ball.name = "ball";
  ball.center = {1, 2, 3};
  ball.radius = 0.5f;
  s.spheres.push_back(ball);
  s.sun = dl::Sun{};
  s.sun->direction = {0, 1, 0};
  s.sun->irradiance = {100, 100, 100};
  return s;
}

dl::SceneDescription with_tracks(std::vector<dl::Track> tracks, int first = 1, int last = 48) {
  dl::SceneDescription s = base_scene();
  s.animation = dl::Animation{first, last, std::move(tracks)};
  return s;
}

void expect_same(const dl::SceneDescription& a, const dl::SceneDescription& b) {
  EXPECT_EQ(a.source, b.source);
  EXPECT_TRUE(Near(a.camera.position, b.camera.position, 0));
  EXPECT_TRUE(Near(a.camera.look_at, b.camera.look_at, 0));
  EXPECT_TRUE(Near(a.camera.up, b.camera.up, 0));
  EXPECT_EQ(a.camera.fov_y, b.camera.fov_y);
  EXPECT_EQ(a.camera.resolution, b.camera.resolution);
  ASSERT_EQ(a.meshes.size(), b.meshes.size());
  for (std::size_t i = 0; i < a.meshes.size(); ++i) {
    const dl::TriangleMesh& m = a.meshes[i];
    const dl::TriangleMesh& n = b.meshes[i];
    EXPECT_EQ(m.name, n.name);
    EXPECT_EQ(m.positions, n.positions);
    EXPECT_EQ(m.indices, n.indices);
    EXPECT_EQ(m.material, n.material);
    EXPECT_TRUE(Near(m.emission.radiance, n.emission.radiance, 0));
    EXPECT_EQ(m.emission.exponent, n.emission.exponent);
    EXPECT_EQ(m.emission.two_sided, n.emission.two_sided);
    EXPECT_EQ(m.transform.matrix(), n.transform.matrix());
  }
  ASSERT_EQ(a.spheres.size(), b.spheres.size());
  for (std::size_t i = 0; i < a.spheres.size(); ++i) {
    EXPECT_TRUE(Near(a.spheres[i].center, b.spheres[i].center, 0));
    EXPECT_EQ(a.spheres[i].radius, b.spheres[i].radius);
    EXPECT_TRUE(Near(a.spheres[i].emission.radiance, b.spheres[i].emission.radiance, 0));
    EXPECT_EQ(a.spheres[i].transform.matrix(), b.spheres[i].transform.matrix());
  }
  ASSERT_EQ(a.sun.has_value(), b.sun.has_value());
  if (a.sun) {
    EXPECT_TRUE(Near(a.sun->direction, b.sun->direction, 0));
    EXPECT_TRUE(Near(a.sun->irradiance, b.sun->irradiance, 0));
    EXPECT_EQ(a.sun->angular_diameter, b.sun->angular_diameter);
  }
  EXPECT_EQ(a.animation.has_value(), b.animation.has_value());
  EXPECT_EQ(a.warnings, b.warnings);
}

TEST(Animation, SceneWithoutAnimationIsUnchanged) {
  const dl::SceneDescription s = base_scene();
  for (double frame : {-5.0, 0.0, 1.0, 2.5, 1000.0}) expect_same(dl::at_frame(s, frame), s);
}

TEST(Animation, SceneWithEmptyAnimationIsUnchanged) {
  const dl::SceneDescription s = with_tracks({});
  expect_same(dl::at_frame(s, 7.0), s);
}

TEST(Animation, LinearInterpolationAtFractionalFrames) {
  dl::SceneDescription s = with_tracks({track(
      Target::CameraPosition, {{1, {0, 0, 0}}, {11, {10, 20, -10}}, {21, {10, 0, -10}}})});
  s.camera.look_at = {0, 1, -50};  // never along up from any of these positions
  EXPECT_TRUE(Near(dl::at_frame(s, 3.5).camera.position, {2.5f, 5, -2.5f}));
  EXPECT_TRUE(Near(dl::at_frame(s, 1.0).camera.position, {0, 0, 0}));
  EXPECT_TRUE(Near(dl::at_frame(s, 11.0).camera.position, {10, 20, -10}));  // exactly on a key
  EXPECT_TRUE(Near(dl::at_frame(s, 16.0).camera.position, {10, 10, -10}));  // second segment
  EXPECT_TRUE(Near(dl::at_frame(s, 20.75).camera.position, {10, 0.5f, -10}));
}

TEST(Animation, FractionalKeyFrames) {
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraLookAt, {{0.5, {0, 0, 0}}, {1.5, {4, 0, 0}}})});
  EXPECT_TRUE(Near(dl::at_frame(s, 1.0).camera.look_at, {2, 0, 0}));
  EXPECT_TRUE(Near(dl::at_frame(s, 1.25).camera.look_at, {3, 0, 0}));
}

TEST(Animation, HeldConstantBeforeTheFirstAndAfterTheLastKey) {
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraPosition, {{5, {1, 2, 3}}, {10, {4, 5, 6}}})}, 1, 20);
  for (double frame : {1.0, 2.0, 4.999, 5.0}) EXPECT_TRUE(Near(dl::at_frame(s, frame).camera.position, {1, 2, 3})) << frame;
  for (double frame : {10.0, 10.001, 15.0, 20.0}) EXPECT_TRUE(Near(dl::at_frame(s, frame).camera.position, {4, 5, 6})) << frame;
}

TEST(Animation, FramesOutsideTheAnimationRangeClampToTheEndKeys) {
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraPosition, {{1, {1, 2, 3}}, {48, {4, 5, 6}}})}, 1, 48);
  EXPECT_TRUE(Near(dl::at_frame(s, 0.0).camera.position, {1, 2, 3}));
  EXPECT_TRUE(Near(dl::at_frame(s, -100.0).camera.position, {1, 2, 3}));
  EXPECT_TRUE(Near(dl::at_frame(s, 49.0).camera.position, {4, 5, 6}));
  EXPECT_TRUE(Near(dl::at_frame(s, 1e9).camera.position, {4, 5, 6}));
}

TEST(Animation, SingleKeyIsConstant) {
  const dl::SceneDescription s = with_tracks({track(Target::CameraUp, {{3, {1, 0, 0}}})});
  for (double frame : {-1.0, 3.0, 100.0}) EXPECT_TRUE(Near(dl::at_frame(s, frame).camera.up, {1, 0, 0}));
}

TEST(Animation, CameraFovYIsAScalar) {
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraFovY, {{1, glm::vec3(40)}, {5, glm::vec3(60)}})});
  const dl::SceneDescription f = dl::at_frame(s, 2.0);
  EXPECT_FLOAT_EQ(f.camera.fov_y, 45.0f);
  // Nothing else of the camera moves.
  EXPECT_TRUE(Near(f.camera.position, s.camera.position, 0));
  EXPECT_TRUE(Near(f.camera.look_at, s.camera.look_at, 0));
  EXPECT_TRUE(Near(f.camera.up, s.camera.up, 0));
  EXPECT_EQ(f.camera.resolution, s.camera.resolution);
}

TEST(Animation, ShapeTranslateMovesOnlyThatShapesTransform) {
  const dl::SceneDescription s =
      with_tracks({track(Target::ShapeTranslate, {{1, {0, 5, 0}}, {3, {2, 5, -4}}}, "lamp")});
  const dl::SceneDescription f = dl::at_frame(s, 2.0);
  ASSERT_EQ(f.meshes.size(), 2u);
  EXPECT_TRUE(Near(f.meshes[0].transform.translate, {1, 5, -2}));
  // Rotation and scale are kept; the geometry itself is untouched.
  EXPECT_TRUE(Near(f.meshes[0].transform.rotate_axis, {1, 0, 0}, 0));
  EXPECT_EQ(f.meshes[0].transform.rotate_degrees, 30.0f);
  EXPECT_TRUE(Near(f.meshes[0].transform.scale, glm::vec3(2), 0));
  EXPECT_EQ(f.meshes[0].positions, s.meshes[0].positions);
  // Other shapes do not move.
  EXPECT_TRUE(f.meshes[1].transform.is_identity());
  EXPECT_TRUE(f.spheres[0].transform.is_identity());
  // The input is not modified.
  EXPECT_TRUE(Near(s.meshes[0].transform.translate, {0, 5, 0}, 0));
}

TEST(Animation, ShapeTranslateMovesEveryMeshOfAnImportedShapeAndSpheres) {
  dl::SceneDescription s = with_tracks({track(Target::ShapeTranslate, {{1, {1, 1, 1}}}, "box"),
                                        track(Target::ShapeTranslate, {{1, {0, 0, 7}}}, "ball")});
  s.meshes.push_back(triangle("box"));  // an imported file expands into meshes sharing the name
  s.meshes.push_back(triangle("box"));
  const dl::SceneDescription f = dl::at_frame(s, 1.0);
  EXPECT_TRUE(Near(f.meshes[2].transform.translate, {1, 1, 1}));
  EXPECT_TRUE(Near(f.meshes[3].transform.translate, {1, 1, 1}));
  EXPECT_TRUE(Near(f.spheres[0].transform.translate, {0, 0, 7}));
  EXPECT_TRUE(Near(f.spheres[0].center, {1, 2, 3}, 0));  // translate is not center
  EXPECT_TRUE(f.meshes[1].transform.is_identity());
}

TEST(Animation, ShapeEmissionChangesRadianceOnly) {
  const dl::SceneDescription s = with_tracks(
      {track(Target::ShapeEmission, {{1, {10, 8, 6}}, {11, {0, 0, 0}}}, "lamp"),
       track(Target::ShapeEmission, {{1, {0, 0, 0}}, {11, {20, 20, 20}}}, "ball")});
  const dl::SceneDescription f = dl::at_frame(s, 8.5);
  EXPECT_TRUE(Near(f.meshes[0].emission.radiance, {2.5f, 2, 1.5f}));
  EXPECT_EQ(f.meshes[0].emission.exponent, 2.0f);
  EXPECT_TRUE(f.meshes[0].emission.two_sided);
  EXPECT_TRUE(Near(f.spheres[0].emission.radiance, glm::vec3(15)));
  EXPECT_FALSE(f.meshes[1].emission.is_emissive());
  EXPECT_FALSE(dl::at_frame(s, 11.0).meshes[0].emission.is_emissive());
  EXPECT_FALSE(dl::at_frame(s, 1.0).spheres[0].emission.is_emissive());
}

TEST(Animation, SphereCenterMovesTheSphere) {
  const dl::SceneDescription s =
      with_tracks({track(Target::SphereCenter, {{1, {1, 2, 3}}, {5, {5, 2, -1}}}, "ball")});
  const dl::SceneDescription f = dl::at_frame(s, 4.0);
  EXPECT_TRUE(Near(f.spheres[0].center, {4, 2, 0}));
  EXPECT_EQ(f.spheres[0].radius, 0.5f);
  EXPECT_TRUE(f.spheres[0].transform.is_identity());
}

TEST(Animation, SunDirectionIsRenormalized) {
  const dl::SceneDescription s =
      with_tracks({track(Target::SunDirection, {{1, {0, 1, 0}}, {3, {1, 0, 0}}})});
  const dl::SceneDescription f = dl::at_frame(s, 2.0);
  ASSERT_TRUE(f.sun.has_value());
  EXPECT_TRUE(Near(f.sun->direction, glm::vec3(1, 1, 0) / std::sqrt(2.0f)));
  EXPECT_NEAR(glm::length(f.sun->direction), 1.0f, 1e-6f);
  EXPECT_TRUE(Near(dl::at_frame(s, 2.5).sun->direction, glm::normalize(glm::vec3(0.75f, 0.25f, 0))));
  // Unnormalized keys are normalized too.
  const dl::SceneDescription t = with_tracks({track(Target::SunDirection, {{1, {0, 0, 5}}})});
  EXPECT_TRUE(Near(dl::at_frame(t, 1.0).sun->direction, {0, 0, 1}));
}

TEST(Animation, SunIrradiance) {
  const dl::SceneDescription s =
      with_tracks({track(Target::SunIrradiance, {{0, {0, 0, 0}}, {10, {1000, 500, 100}}})});
  const dl::SceneDescription f = dl::at_frame(s, 1.0);
  EXPECT_TRUE(Near(f.sun->irradiance, {100, 50, 10}));
  EXPECT_TRUE(Near(f.sun->direction, {0, 1, 0}, 0));
  EXPECT_EQ(f.sun->angular_diameter, 0.53f);
}

TEST(Animation, SeveralTracksAtOnce) {
  const dl::SceneDescription s = with_tracks(
      {track(Target::CameraPosition, {{1, {0, 1, 3.5f}}, {48, {1, 1, 3}}}),
       track(Target::CameraLookAt, {{1, {0, 1, 0}}, {48, {0, 0, 0}}}),
       track(Target::ShapeEmission, {{1, {17, 12, 4}}, {48, {0, 0, 0}}}, "lamp")});
  const dl::SceneDescription f = dl::at_frame(s, 24.5);
  EXPECT_TRUE(Near(f.camera.position, {0.5f, 1, 3.25f}));
  EXPECT_TRUE(Near(f.camera.look_at, {0, 0.5f, 0}));
  EXPECT_TRUE(Near(f.meshes[0].emission.radiance, {8.5f, 6, 2}));
}

TEST(Animation, TrackOfAShapeThatIsNotThereChangesNothing) {
  const dl::SceneDescription s =
      with_tracks({track(Target::ShapeTranslate, {{1, {9, 9, 9}}}, "nothing")});
  dl::SceneDescription expected = s;
  expect_same(dl::at_frame(s, 1.0), expected);
}

// The format's own example, read from JSON and evaluated.
TEST(Animation, LoadedSceneEvaluates) {
  std::random_device rd;
  const fs::path dir =
      fs::temp_directory_path() / ("dl_animation_test_" + std::to_string(rd()));
  fs::create_directories(dir);
  const fs::path file = dir / "scene.json";
  std::ofstream(file) << R"({
  "directlight": 1,
  "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]},
  "shapes": [
    {"type": "triangles", "name": "lamp1", "positions": [[-0.2, 1.99, -0.2], [0.2, 1.99, -0.2], [0, 1.99, 0.2]],
     "indices": [[0, 1, 2]], "emission": [17, 12, 4]},
    {"type": "sphere", "name": "bulb", "center": [0.5, 0.4, 0], "radius": 0.1, "emission": [40, 40, 40]}
  ],
  "sun": {"direction": [0.3, 1, 0.2], "irradiance": [1000, 950, 900]},
  "animation": {"frames": [1, 48],
                "tracks": [{"target": "camera.position", "keys": [[1, [0, 1, 3.5]], [48, [1, 1, 3.0]]]},
                           {"target": "lamp1.emission", "keys": [[1, [17, 12, 4]], [48, [0, 0, 0]]]},
                           {"target": "bulb.center", "keys": [[1, [0.5, 0.4, 0]], [11, [0.5, 1.4, 0]]]},
                           {"target": "camera.fov_y", "keys": [[1, 30], [48, 77]]},
                           {"target": "sun.direction", "keys": [[1, [0, 2, 0]], [48, [0, 0, 2]]]}]}
})";
  const dl::SceneDescription s = dl::load_scene(file);
  std::error_code ec;
  fs::remove_all(dir, ec);

  const dl::SceneDescription f = dl::at_frame(s, 24.5);
  EXPECT_TRUE(Near(f.camera.position, {0.5f, 1, 3.25f}));
  EXPECT_TRUE(Near(f.meshes[0].emission.radiance, {8.5f, 6, 2}));
  EXPECT_TRUE(Near(f.spheres[0].center, {0.5f, 1.4f, 0}));  // after its last key
  EXPECT_FLOAT_EQ(f.camera.fov_y, 53.5f);
  EXPECT_TRUE(Near(f.sun->direction, glm::normalize(glm::vec3(0, 1, 1))));
  EXPECT_TRUE(Near(dl::at_frame(s, 6.0).spheres[0].center, {0.5f, 0.9f, 0}));
  EXPECT_TRUE(Near(dl::at_frame(s, 0.0).camera.position, {0, 1, 3.5f}));
  EXPECT_TRUE(Near(dl::at_frame(s, 100.0).camera.position, {1, 1, 3}));
  EXPECT_FALSE(dl::at_frame(s, 48.0).meshes[0].emission.is_emissive());
  EXPECT_FLOAT_EQ(dl::at_frame(s, 1.0).camera.fov_y, 30.0f);
}

// ------------------------------------------------------------------------------------------------
// Node animations

using Sampler = dl::NodeAnimation::Sampler;
using Interpolation = Sampler::Interpolation;

std::shared_ptr<const Sampler> sampler(Interpolation interpolation, std::vector<float> times,
                                       std::vector<glm::vec4> values) {
  auto s = std::make_shared<Sampler>();
  s->interpolation = interpolation;
  s->times = std::move(times);
  s->values = std::move(values);
  return s;
}

// One animated node whose samplers are given, under a static translation (0, 0, -1).
std::shared_ptr<dl::NodeAnimation> one_node(std::shared_ptr<const Sampler> translation,
                                            std::shared_ptr<const Sampler> rotation = nullptr) {
  auto a = std::make_shared<dl::NodeAnimation>();
  a->source = "test.gltf: nodes[0]";
  dl::NodeAnimation::Node node;
  node.parent[3] = glm::vec4(0, 0, -1, 1);
  node.translation_sampler = std::move(translation);
  node.rotation_sampler = std::move(rotation);
  a->chain.push_back(node);
  return a;
}

glm::vec3 apply(const glm::mat4& m, const glm::vec3& p) { return glm::vec3(m * glm::vec4(p, 1)); }

TEST(NodeAnimation, CubicSplineIsGltfsHermite) {
  // Keys at 1 s and 3 s: values (0,0,0) and (1,0,0), out-tangent of key 0 (2,0,0), in-tangent of
  // key 1 (0,4,0), per unit time: p(u) = h00 v0 + d h10 b0 + h01 v1 + d h11 a1 with d = 2 s.
  const auto a = one_node(sampler(Interpolation::CubicSpline, {1, 3},
                                  {{7, 7, 7, 0}, {0, 0, 0, 0}, {2, 0, 0, 0},
                                   {0, 4, 0, 0}, {1, 0, 0, 0}, {7, 7, 7, 0}}));
  for (double u : {0.0, 0.25, 0.5, 0.9, 1.0}) {
    const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
    const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
    const glm::vec3 expected(static_cast<float>(h01 + 2 * 2 * h10), static_cast<float>(2 * 4 * h11),
                             -1.0f);
    (void)h00;  // v0 = 0
    EXPECT_TRUE(Near(apply(a->world_matrix(1 + 2 * u), {0, 0, 0}), expected)) << u;
  }
  // Outside the keys the values (not the tangents) hold.
  EXPECT_TRUE(Near(apply(a->world_matrix(0.0), {0, 0, 0}), {0, 0, -1}));
  EXPECT_TRUE(Near(apply(a->world_matrix(10.0), {0, 0, 0}), {1, 0, -1}));
}

TEST(NodeAnimation, CubicSplineRotationsAreRenormalized) {
  const float h = std::sqrt(0.5f);
  // Zero tangents between identity and 90 degrees about +z: the Hermite blend of the two
  // quaternions, renormalized, is a rotation about +z by a smoothstepped angle.
  const auto a = one_node(nullptr, sampler(Interpolation::CubicSpline, {0, 1},
                                           {{0, 0, 0, 0}, {0, 0, 0, 1}, {0, 0, 0, 0},
                                            {0, 0, 0, 0}, {0, 0, h, h}, {0, 0, 0, 0}}));
  const glm::mat4 m = a->world_matrix(0.5);
  // Halfway the blend is symmetric: 45 degrees, and the matrix is a pure rotation.
  EXPECT_TRUE(Near(apply(m, {1, 0, 0}), {h, h, -1}));
  EXPECT_NEAR(glm::determinant(glm::mat3(m)), 1.0f, 1e-5f);
}

TEST(NodeAnimation, SlerpTakesTheShortPath) {
  // q and -q are the same rotation: from identity to -(90 degrees about +z) turns by +90 degrees,
  // not the long way round.
  const float h = std::sqrt(0.5f);
  const auto a =
      one_node(nullptr, sampler(Interpolation::Linear, {0, 1}, {{0, 0, 0, 1}, {0, 0, -h, -h}}));
  EXPECT_TRUE(Near(apply(a->world_matrix(0.5), {1, 0, 0}), {h, h, -1}));
  EXPECT_TRUE(Near(apply(a->world_matrix(1.0), {1, 0, 0}), {0, 1, -1}));
}

TEST(NodeAnimation, StaticPoseWhereNoSamplerAndMalformedSamplersAreIgnored) {
  auto a = one_node(sampler(Interpolation::Linear, {0, 1}, {{1, 0, 0, 0}}));  // 1 value, 2 keys
  a->chain[0].translation = {0, 2, 0};
  a->chain[0].scale = {3, 3, 3};
  a->below[3] = glm::vec4(1, 0, 0, 1);
  // parent * T(0,2,0) * S(3) * below: (0,0,0) -> (1,0,0) -> (3,0,0) -> (3,2,0) -> (3,2,-1).
  EXPECT_TRUE(Near(apply(a->world_matrix(0.5), {0, 0, 0}), {3, 2, -1}));
  a->chain[0].translation_sampler = sampler(Interpolation::Step, {}, {});
  EXPECT_TRUE(Near(apply(a->world_matrix(0.5), {0, 0, 0}), {3, 2, -1}));
}

dl::SceneDescription node_animated_scene() {
  dl::SceneDescription s = base_scene();
  s.meshes[1].node_animation = one_node(
      sampler(Interpolation::Linear, {0, 2}, {{0, 0, 0, 0}, {4, 0, 0, 0}}));
  s.gltf_animation_seconds = 2.0;
  return s;
}

TEST(NodeAnimation, AtFrameWithoutAnAnimationBlockStartsAtFrameOne) {
  const dl::SceneDescription s = node_animated_scene();
  // t = (frame - 1) / fps; the translation is (2t, 0, 0) under (0, 0, -1).
  EXPECT_TRUE(Near(dl::at_frame(s, 1.0).meshes[1].positions[1], {1, 0, -1}));
  EXPECT_TRUE(Near(dl::at_frame(s, 13.0).meshes[1].positions[1], {2, 0, -1}));
  EXPECT_TRUE(Near(dl::at_frame(s, 13.0, 12.0).meshes[1].positions[1], {3, 0, -1}));
  EXPECT_TRUE(Near(dl::at_frame(s, 7.0, 12.0).meshes[1].positions[1], {2, 0, -1}));
  // Other meshes are untouched, and the result is static.
  const dl::SceneDescription f = dl::at_frame(s, 13.0);
  EXPECT_EQ(f.meshes[0].positions, s.meshes[0].positions);
  EXPECT_FALSE(f.meshes[1].node_animation);
  EXPECT_EQ(dl::at_frame(f, 40.0).meshes[1].positions, f.meshes[1].positions);
}

TEST(NodeAnimation, AnimationBlockFirstFrameIsTimeZeroAndTracksApplyAfter) {
  dl::SceneDescription s = node_animated_scene();
  s.camera.node_animation = one_node(
      sampler(Interpolation::Linear, {0, 1}, {{0, 0, 0, 0}, {0, 10, 0, 0}}));
  s.animation = dl::Animation{5, 50, {track(Target::CameraLookAt, {{1, {0, 0, -50}}})}};
  // Frame 17 at 24 fps is t = 0.5 s.
  const dl::SceneDescription f = dl::at_frame(s, 17.0);
  EXPECT_TRUE(Near(f.meshes[1].positions[1], {2, 0, -1}));
  EXPECT_TRUE(Near(f.camera.position, {0, 5, -1}));
  EXPECT_TRUE(Near(f.camera.up, {0, 1, 0}));
  EXPECT_TRUE(Near(f.camera.look_at, {0, 0, -50}));  // the track wins over the node
  EXPECT_FALSE(f.camera.node_animation);
  EXPECT_TRUE(Near(dl::at_frame(s, 5.0).camera.position, {0, 0, -1}));
}

TEST(NodeAnimation, AnimatedSunFollowsItsNodesZ) {
  dl::SceneDescription s = base_scene();
  const float h = std::sqrt(0.5f);
  s.sun->node_animation =
      one_node(nullptr, sampler(Interpolation::Linear, {0, 1}, {{0, 0, 0, 1}, {h, 0, 0, h}}));
  EXPECT_TRUE(Near(dl::at_frame(s, 1.0).sun->direction, {0, 0, 1}));
  EXPECT_TRUE(Near(dl::at_frame(s, 13.0).sun->direction, {0, -h, h}));
  EXPECT_TRUE(Near(dl::at_frame(s, 25.0).sun->direction, {0, -1, 0}));
  EXPECT_TRUE(Near(dl::at_frame(s, 25.0).sun->irradiance, {100, 100, 100}, 0));
}

TEST(NodeAnimation, NonFinitePositionsAreRefused) {
  dl::SceneDescription s = base_scene();
  const float big = std::numeric_limits<float>::max();
  auto a = one_node(sampler(Interpolation::Linear, {0, 1}, {{0, 0, 0, 0}, {big, 0, 0, 0}}));
  a->chain[0].scale = {4, 4, 4};
  s.meshes[0].node_animation = a;
  s.meshes[0].positions[1] = {big, 0, 0};
  try {
    dl::at_frame(s, 25.0);
    ADD_FAILURE() << "no dl::Error";
  } catch (const dl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("test.gltf: nodes[0]: at frame 25"), std::string::npos)
        << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// Every frame's camera and sun are checked (issue 15: a bad frame aborted inside Embree)

// at_frame(s, frame) throws a dl::Error whose message contains every one of `parts`.
AssertionResult FrameFails(const dl::SceneDescription& s, double frame,
                           std::initializer_list<std::string> parts) {
  try {
    dl::at_frame(s, frame);
    return AssertionFailure() << "frame " << frame << " was accepted";
  } catch (const dl::Error& e) {
    for (const std::string& part : parts)
      if (std::string(e.what()).find(part) == std::string::npos)
        return AssertionFailure() << "message \"" << e.what() << "\" lacks \"" << part << "\"";
    return AssertionSuccess();
  }
}

TEST(Animation, CameraTrackReachingLookAtFailsThatFrameAlone) {
  // The default camera looks from (0, 1, 3.5) at (0, 1, 0); the track passes through look_at.
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraPosition, {{1, {0, 1, 2}}, {2, {0, 1, 0}}, {3, {0, 1, -2}}})});
  EXPECT_NO_THROW(dl::at_frame(s, 1.0));
  EXPECT_TRUE(FrameFails(s, 2.0, {"test: camera.look_at at frame 2: ", "equals camera.position"}));
  EXPECT_NO_THROW(dl::at_frame(s, 3.0));
}

TEST(Animation, CameraUpTrackAlongTheViewFails) {
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraUp, {{1, {0, 1, 0}}, {3, {0, 0, 1}}})});
  EXPECT_NO_THROW(dl::at_frame(s, 1.0));
  EXPECT_TRUE(FrameFails(s, 3.0, {"camera.up at frame 3: ", "parallel"}));
}

TEST(Animation, CameraPositionBeyondTheTraceableBoundFails) {
  // Finite floats all, but Embree refuses rays from beyond 1.8e18.
  const dl::SceneDescription s =
      with_tracks({track(Target::CameraPosition, {{1, {0, 1, 3.5f}}, {2, {0, 1, 1e38f}}})});
  EXPECT_NO_THROW(dl::at_frame(s, 1.0));
  EXPECT_TRUE(FrameFails(s, 2.0, {"camera.position at frame 2: ", "traceable bound"}));
  EXPECT_TRUE(FrameFails(s, 1.5, {"camera.position at frame 1.5: "}));
}

TEST(Animation, StaticCameraIsCheckedToo) {
  dl::SceneDescription s = base_scene();
  s.camera.position = {0, 0, 3e38f};
  EXPECT_TRUE(FrameFails(s, 1.0, {"camera.position at frame 1: "}));
  s = base_scene();
  s.camera.fov_y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(FrameFails(s, 1.0, {"camera.fov_y at frame 1: "}));
}

TEST(Animation, SunDirectionTrackThroughZeroFails) {
  // Opposite keys: the direction interpolates through (0, 0, 0) at frame 2, where it was kept
  // from the frame before without a word.
  const dl::SceneDescription s =
      with_tracks({track(Target::SunDirection, {{1, {0, 1, 0}}, {3, {0, -1, 0}}})});
  EXPECT_NO_THROW(dl::at_frame(s, 1.0));
  EXPECT_TRUE(FrameFails(s, 2.0, {"sun.direction at frame 2: ", "zero"}));
}

TEST(Animation, AnimatedGltfCameraBeyondTheBoundFails) {
  dl::SceneDescription s = base_scene();
  const float big = 1e30f;
  s.camera.node_animation = one_node(sampler(Interpolation::Linear, {0, 1}, {{0, 0, 0, 0}, {big, 0, 0, 0}}));
  EXPECT_NO_THROW(dl::at_frame(s, 1.0));
  EXPECT_TRUE(FrameFails(s, 25.0, {"camera.position at frame 25: "}));
}

TEST(FrameRange, FromTheBlockOrTheGltfAnimation) {
  dl::SceneDescription s = base_scene();
  EXPECT_EQ(dl::frame_range(s), std::make_pair(1, 1));
  s.gltf_animation_seconds = 2.0;
  EXPECT_EQ(dl::frame_range(s), std::make_pair(1, 49));
  EXPECT_EQ(dl::frame_range(s, 30.0), std::make_pair(1, 61));
  // A Blender export of frames 1..48 at 24 fps ends at 47/24 s, stored as a float.
  s.gltf_animation_seconds = static_cast<double>(47.0f / 24.0f);
  EXPECT_EQ(dl::frame_range(s, 24.0), std::make_pair(1, 48));
  s.gltf_animation_seconds = 0.01;
  EXPECT_EQ(dl::frame_range(s, 24.0), std::make_pair(1, 2));
  s.animation = dl::Animation{3, 9, {}};
  EXPECT_EQ(dl::frame_range(s, 24.0), std::make_pair(3, 9));
  EXPECT_THROW(dl::frame_range(s, 0.0), dl::Error);
}

}  // namespace
