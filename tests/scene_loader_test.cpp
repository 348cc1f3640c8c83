// The JSON scene loader against docs/scene_format.md: every key of the format's example is read with
// the right values and defaults, and every invalid input is refused with a dl::Error whose message
// is "FILE: ELEMENT: PROBLEM". Each test writes its files to its own temporary folder.

#include <directlight/error.h>
#include <directlight/scene_loader.h>

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <glm/glm.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <string_view>


namespace {

namespace fs = std::filesystem;
using ::testing::AssertionFailure;
using ::testing::AssertionResult;
using ::testing::AssertionSuccess;

AssertionResult Near(const glm::vec3& actual, const glm::vec3& expected, float tol = 1e-6f) {
  for (int c = 0; c < 3; ++c)
    if (!(std::abs(actual[c] - expected[c]) <= tol))
      return AssertionFailure() << "(" << actual.x << ", " << actual.y << ", " << actual.z
                                << ") != (" << expected.x << ", " << expected.y << ", "
                                << expected.z << ") within " << tol;
  return AssertionSuccess();
}

// load_scene(file) throws a dl::Error (and nothing else) whose message starts with
// "FILE: ELEMENT: " (just "FILE: " if element is empty) and mentions `keyword` after that.
AssertionResult LoadFails(const fs::path& file, std::string_view element, std::string_view keyword) {
  try {
    const dl::SceneDescription scene = dl::load_scene(file);
    return AssertionFailure() << "loaded without an error (" << scene.meshes.size() << " meshes, "
                              << scene.spheres.size() << " spheres)";
  } catch (const dl::Error& e) {
    const std::string message = e.what();
    std::string prefix = file.string() + ": ";
    if (!element.empty()) prefix += std::string(element) + ": ";
    if (message.rfind(prefix, 0) != 0)
      return AssertionFailure() << "message \"" << message << "\" does not start with \"" << prefix
                                << "\"";
    if (message.find(keyword, prefix.size()) == std::string::npos)
      return AssertionFailure() << "message \"" << message << "\" does not mention \"" << keyword
                                << "\"";
    return AssertionSuccess();
  } catch (const std::exception& e) {
    return AssertionFailure() << "threw an exception that is not a dl::Error: " << e.what();
  }
}

// A valid minimal scene with `rest` (", \"key\": value" pieces) added to its top-level object.
std::string scene(std::string_view rest = "") {
  return R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]})" +
         std::string(rest) + "}";
}

// A valid minimal scene whose shapes are `shapes` (the array's contents).
std::string with_shapes(std::string_view shapes) {
  return scene(R"(, "shapes": [)" + std::string(shapes) + "]");
}

// Each test gets a fresh folder ROOT/scene for its scene file; ROOT itself is "outside" it.
class SceneLoader : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::random_device rd;
    root_ = fs::temp_directory_path() /
            ("dl_scene_loader_test_" + std::string(info->name()) + "_" + std::to_string(rd()));
    dir_ = root_ / "scene";
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }

  static fs::path write(const fs::path& file, std::string_view text) {
    fs::create_directories(file.parent_path());
    std::ofstream out(file, std::ios::binary);
    out << text;
    return file;
  }
  fs::path write_scene(std::string_view text) const { return write(dir_ / "scene.json", text); }

  // Writes `text` as the scene and expects loading it to fail naming `element` and `keyword`.
  AssertionResult Fails(std::string_view text, std::string_view element,
                        std::string_view keyword) const {
    return LoadFails(write_scene(text), element, keyword);
  }

  // Copies the shared Cornell box OBJ and MTL into dir_/meshes.
  void copy_cornell_box() const {
    const fs::path from = fs::path(DL_SOURCE_DIR) / "scenes" / "cornell-box-original";
    fs::create_directories(dir_ / "meshes");
    for (const char* f : {"CornellBox-Original.obj", "CornellBox-Original.mtl"})
      fs::copy_file(from / f, dir_ / "meshes" / f, fs::copy_options::overwrite_existing);
  }

  fs::path root_;
  fs::path dir_;
};

// ---------------------------------------------------------------------------------------------
// Valid scenes

TEST_F(SceneLoader, FullSceneReadsEveryKey) {
  const fs::path file = write_scene(R"({
  "directlight": 1,
  "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "up": [0.1, 1, 0],
             "fov_y": 55, "resolution": [640, 360]},
  "materials": {"white": {"albedo": [0.73, 0.73, 0.73]},
                "glossy": {"albedo": [0.3, 0.2, 0.1], "specular": [0.5, 0.6, 0.7], "exponent": 20}},
  "shapes": [
    {"type": "quad", "name": "floor", "corner": [-1, 0, -1], "edge1": [0, 0, 2], "edge2": [2, 0, 0],
     "material": "white"},
    {"type": "triangles", "name": "lamp1",
     "positions": [[-0.2, 1.99, -0.2], [0.2, 1.99, -0.2], [0, 1.99, 0.2]],
     "indices": [[0, 1, 2]], "material": "glossy", "emission": [17, 12, 4], "two_sided": true,
     "emission_exponent": 2.5,
     "transform": {"translate": [1, 2, 3], "rotate": [0, 0, 2, 90], "scale": [1, 2, 3]}},
    {"type": "sphere", "name": "bulb", "center": [0.5, 0.4, 0], "radius": 0.1,
     "emission": [40, 40, 40], "emission_exponent": 1, "transform": {"scale": 2}}
  ],
  "sun": {"direction": [0.3, 1, 0.2], "irradiance": [1000, 950, 900], "angular_diameter": 0.25},
  "animation": {"frames": [1, 48],
                "tracks": [{"target": "camera.position", "keys": [[1, [0, 1, 3.5]], [48, [1, 1, 3.0]]]},
                           {"target": "lamp1.emission", "keys": [[1, [17, 12, 4]], [48, [0, 0, 0]]]},
                           {"target": "camera.look_at", "keys": [[1, [0, 1, 0]]]},
                           {"target": "camera.up", "keys": [[1, [0, 1, 0]]]},
                           {"target": "camera.fov_y", "keys": [[1, 40], [10.5, 50], [48, 60]]},
                           {"target": "sun.direction", "keys": [[1, [0, 1, 0]]]},
                           {"target": "sun.irradiance", "keys": [[1, [1, 2, 3]]]},
                           {"target": "floor.translate", "keys": [[1, [0, 0, 0]], [2, [0, 1, 0]]]},
                           {"target": "bulb.center", "keys": [[1, [0.5, 0.4, 0]]]}]}
})");
  const dl::SceneDescription s = dl::load_scene(file);
  EXPECT_EQ(s.source, file.string());
  EXPECT_TRUE(s.warnings.empty());

  EXPECT_TRUE(Near(s.camera.position, {0, 1, 3.5f}));
  EXPECT_TRUE(Near(s.camera.look_at, {0, 1, 0}));
  EXPECT_TRUE(Near(s.camera.up, {0.1f, 1, 0}));
  EXPECT_FLOAT_EQ(s.camera.fov_y, 55.0f);
  EXPECT_EQ(s.camera.resolution, glm::ivec2(640, 360));

  ASSERT_EQ(s.materials.size(), 2u);
  int white = -1;
  int glossy = -1;
  for (int i = 0; i < 2; ++i) (s.materials[static_cast<std::size_t>(i)].name == "white" ? white : glossy) = i;
  ASSERT_GE(white, 0);
  ASSERT_GE(glossy, 0);
  const dl::Material& w = s.materials[static_cast<std::size_t>(white)];
  const dl::Material& g = s.materials[static_cast<std::size_t>(glossy)];
  EXPECT_EQ(g.name, "glossy");
  EXPECT_TRUE(Near(w.albedo, glm::vec3(0.73f)));
  EXPECT_TRUE(Near(w.specular, glm::vec3(0.0f)));
  EXPECT_FLOAT_EQ(w.exponent, 0.0f);
  EXPECT_TRUE(Near(g.albedo, {0.3f, 0.2f, 0.1f}));
  EXPECT_TRUE(Near(g.specular, {0.5f, 0.6f, 0.7f}));
  EXPECT_FLOAT_EQ(g.exponent, 20.0f);

  ASSERT_EQ(s.meshes.size(), 2u);
  const dl::TriangleMesh& floor = s.meshes[0];
  EXPECT_EQ(floor.name, "floor");
  EXPECT_EQ(floor.material, white);
  ASSERT_EQ(floor.positions.size(), 4u);
  ASSERT_EQ(floor.indices.size(), 2u);
  EXPECT_FALSE(floor.emission.is_emissive());
  EXPECT_TRUE(floor.transform.is_identity());

  const dl::TriangleMesh& lamp = s.meshes[1];
  EXPECT_EQ(lamp.name, "lamp1");
  EXPECT_EQ(lamp.material, glossy);
  ASSERT_EQ(lamp.positions.size(), 3u);
  EXPECT_TRUE(Near(lamp.positions[0], {-0.2f, 1.99f, -0.2f}));
  EXPECT_TRUE(Near(lamp.positions[1], {0.2f, 1.99f, -0.2f}));
  EXPECT_TRUE(Near(lamp.positions[2], {0.0f, 1.99f, 0.2f}));
  ASSERT_EQ(lamp.indices.size(), 1u);
  EXPECT_EQ(lamp.indices[0], glm::uvec3(0, 1, 2));
  EXPECT_TRUE(Near(lamp.emission.radiance, {17, 12, 4}));
  EXPECT_TRUE(lamp.emission.two_sided);
  EXPECT_FLOAT_EQ(lamp.emission.exponent, 2.5f);
  EXPECT_TRUE(Near(lamp.transform.translate, {1, 2, 3}));
  EXPECT_TRUE(Near(lamp.transform.rotate_axis, {0, 0, 1}));  // normalized on load
  EXPECT_FLOAT_EQ(lamp.transform.rotate_degrees, 90.0f);
  EXPECT_TRUE(Near(lamp.transform.scale, {1, 2, 3}));
  // Scale, then rotate, then translate: (1, 0, 0) -> (1, 0, 0) -> (0, 1, 0) -> (1, 3, 3).
  const glm::vec4 p = lamp.transform.matrix() * glm::vec4(1, 0, 0, 1);
  EXPECT_TRUE(Near(glm::vec3(p), {1, 3, 3}, 1e-5f));

  ASSERT_EQ(s.spheres.size(), 1u);
  const dl::Sphere& bulb = s.spheres[0];
  EXPECT_EQ(bulb.name, "bulb");
  EXPECT_TRUE(Near(bulb.center, {0.5f, 0.4f, 0}));
  EXPECT_FLOAT_EQ(bulb.radius, 0.1f);
  EXPECT_EQ(bulb.material, -1);
  EXPECT_TRUE(Near(bulb.emission.radiance, glm::vec3(40)));
  EXPECT_FLOAT_EQ(bulb.emission.exponent, 1.0f);
  EXPECT_FALSE(bulb.emission.two_sided);
  EXPECT_TRUE(Near(bulb.transform.scale, glm::vec3(2)));  // a uniform number

  ASSERT_TRUE(s.sun.has_value());
  EXPECT_TRUE(Near(s.sun->direction, glm::normalize(glm::vec3(0.3f, 1, 0.2f))));
  EXPECT_TRUE(Near(s.sun->irradiance, {1000, 950, 900}));
  EXPECT_FLOAT_EQ(s.sun->angular_diameter, 0.25f);

  ASSERT_TRUE(s.animation.has_value());
  const dl::Animation& a = *s.animation;
  EXPECT_EQ(a.first_frame, 1);
  EXPECT_EQ(a.last_frame, 48);
  using T = dl::Track::Target;
  const T expected[] = {T::CameraPosition, T::ShapeEmission,  T::CameraLookAt,
                        T::CameraUp,       T::CameraFovY,     T::SunDirection,
                        T::SunIrradiance,  T::ShapeTranslate, T::SphereCenter};
  ASSERT_EQ(a.tracks.size(), std::size(expected));
  for (std::size_t i = 0; i < a.tracks.size(); ++i) EXPECT_EQ(a.tracks[i].target, expected[i]) << i;
  EXPECT_EQ(a.tracks[1].shape, "lamp1");
  EXPECT_EQ(a.tracks[7].shape, "floor");
  EXPECT_EQ(a.tracks[8].shape, "bulb");
  ASSERT_EQ(a.tracks[0].frames.size(), 2u);
  EXPECT_DOUBLE_EQ(a.tracks[0].frames[0], 1.0);
  EXPECT_DOUBLE_EQ(a.tracks[0].frames[1], 48.0);
  EXPECT_TRUE(Near(a.tracks[0].values[1], {1, 1, 3}));
  EXPECT_TRUE(Near(a.tracks[1].values[0], {17, 12, 4}));
  ASSERT_EQ(a.tracks[4].frames.size(), 3u);
  EXPECT_DOUBLE_EQ(a.tracks[4].frames[1], 10.5);
  EXPECT_FLOAT_EQ(a.tracks[4].values[1].x, 50.0f);  // scalar targets use value.x
}

TEST_F(SceneLoader, DefaultsApplyWhenKeysAreAbsent) {
  const dl::SceneDescription s = dl::load_scene(write_scene(R"({
  "directlight": 1,
  "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]},
  "shapes": [{"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 2]]},
             {"type": "sphere", "center": [0, 0, 0], "radius": 1}],
  "sun": {"direction": [0, 2, 0], "irradiance": [1, 1, 1]}
})"));
  EXPECT_TRUE(Near(s.camera.up, {0, 1, 0}));
  EXPECT_FLOAT_EQ(s.camera.fov_y, 40.0f);
  EXPECT_EQ(s.camera.resolution, glm::ivec2(512, 512));
  EXPECT_TRUE(s.materials.empty());
  ASSERT_EQ(s.meshes.size(), 1u);
  EXPECT_EQ(s.meshes[0].name, "");
  EXPECT_EQ(s.meshes[0].material, -1);
  EXPECT_TRUE(Near(s.meshes[0].emission.radiance, glm::vec3(0)));
  EXPECT_FLOAT_EQ(s.meshes[0].emission.exponent, 0.0f);
  EXPECT_FALSE(s.meshes[0].emission.two_sided);
  EXPECT_TRUE(s.meshes[0].transform.is_identity());
  ASSERT_EQ(s.spheres.size(), 1u);
  EXPECT_EQ(s.spheres[0].material, -1);
  EXPECT_TRUE(s.spheres[0].transform.is_identity());
  ASSERT_TRUE(s.sun.has_value());
  EXPECT_FLOAT_EQ(s.sun->angular_diameter, 0.53f);
  EXPECT_FALSE(s.animation.has_value());
  EXPECT_TRUE(s.warnings.empty());
}

TEST_F(SceneLoader, NoSunAndNoShapesIsValid) {
  const dl::SceneDescription s = dl::load_scene(write_scene(scene()));
  EXPECT_FALSE(s.sun.has_value());
  EXPECT_TRUE(s.meshes.empty());
  EXPECT_TRUE(s.spheres.empty());
}

TEST_F(SceneLoader, QuadIsTwoTrianglesFacingEdge1CrossEdge2) {
  const glm::vec3 c{0.5f, -1, 2}, e1{1, 0.5f, 0}, e2{-0.25f, 0, 2};
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(
      R"({"type": "quad", "corner": [0.5, -1, 2], "edge1": [1, 0.5, 0], "edge2": [-0.25, 0, 2]})")));
  ASSERT_EQ(s.meshes.size(), 1u);
  const dl::TriangleMesh& q = s.meshes[0];
  ASSERT_EQ(q.positions.size(), 4u);
  EXPECT_TRUE(Near(q.positions[0], c));
  EXPECT_TRUE(Near(q.positions[1], c + e1));
  EXPECT_TRUE(Near(q.positions[2], c + e1 + e2));
  EXPECT_TRUE(Near(q.positions[3], c + e2));
  ASSERT_EQ(q.indices.size(), 2u);
  const glm::vec3 front = glm::cross(e1, e2);
  float area = 0;
  for (const glm::uvec3& t : q.indices) {
    for (int k = 0; k < 3; ++k) ASSERT_LT(t[k], 4u);
    const glm::vec3 n = glm::cross(q.positions[t[1]] - q.positions[t[0]],
                                   q.positions[t[2]] - q.positions[t[0]]);
    EXPECT_GT(glm::dot(glm::normalize(n), glm::normalize(front)), 0.99999f);
    area += 0.5f * glm::length(n);
  }
  EXPECT_NEAR(area, glm::length(front), 1e-5f);  // the two halves cover the parallelogram
}

TEST_F(SceneLoader, SunDirectionIsNormalized) {
  const dl::SceneDescription s = dl::load_scene(
      write_scene(scene(R"(, "sun": {"direction": [3, 4, 12], "irradiance": [1, 2, 3],
                                      "angular_diameter": 0})")));
  ASSERT_TRUE(s.sun.has_value());
  EXPECT_TRUE(Near(s.sun->direction, glm::vec3(3, 4, 12) / 13.0f));
  EXPECT_FLOAT_EQ(glm::length(s.sun->direction), 1.0f);
  EXPECT_FLOAT_EQ(s.sun->angular_diameter, 0.0f);  // 0 is allowed: a delta direction
}

TEST_F(SceneLoader, ScaleArrayAndSphereWithUniformScaleArray) {
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(R"(
    {"type": "sphere", "center": [0, 0, 0], "radius": 1, "transform": {"scale": [3, 3, 3]}},
    {"type": "quad", "corner": [0, 0, 0], "edge1": [1, 0, 0], "edge2": [0, 1, 0],
     "transform": {"scale": [1, -2, 0.5]}})")));
  ASSERT_EQ(s.spheres.size(), 1u);
  EXPECT_TRUE(Near(s.spheres[0].transform.scale, glm::vec3(3)));
  ASSERT_EQ(s.meshes.size(), 1u);
  EXPECT_TRUE(Near(s.meshes[0].transform.scale, {1, -2, 0.5f}));
}

TEST_F(SceneLoader, DegenerateEmissiveTrianglesAreDroppedWithACountingWarning) {
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(R"(
    {"type": "triangles", "name": "lamp", "emission": [1, 1, 1],
     "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]],
     "indices": [[0, 1, 3], [0, 1, 2], [2, 2, 1]]})")));
  ASSERT_EQ(s.meshes.size(), 1u);
  ASSERT_EQ(s.meshes[0].indices.size(), 1u);
  EXPECT_EQ(s.meshes[0].indices[0], glm::uvec3(0, 1, 2));
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("2"), std::string::npos) << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("degenerate"), std::string::npos) << s.warnings[0];
}

TEST_F(SceneLoader, DegenerateTrianglesThatDoNotEmitAreKept) {
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(R"(
    {"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [2, 0, 0]], "indices": [[0, 1, 2]]})")));
  ASSERT_EQ(s.meshes.size(), 1u);
  EXPECT_EQ(s.meshes[0].indices.size(), 1u);
  EXPECT_TRUE(s.warnings.empty());
}

TEST_F(SceneLoader, ObjShapeImportsTheCornellBox) {
  copy_cornell_box();
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(
      R"({"type": "obj", "name": "box", "file": "meshes/CornellBox-Original.obj",
          "transform": {"translate": [0, -1, 0], "scale": 1}})")));
  ASSERT_FALSE(s.meshes.empty());
  bool emissive = false;
  for (const dl::TriangleMesh& m : s.meshes) {
    EXPECT_EQ(m.name, "box");
    EXPECT_TRUE(Near(m.transform.translate, {0, -1, 0}));
    EXPECT_FALSE(m.indices.empty());
    for (const glm::uvec3& t : m.indices)
      for (int k = 0; k < 3; ++k) ASSERT_LT(t[k], m.positions.size());
    ASSERT_GE(m.material, 0);
    ASSERT_LT(static_cast<std::size_t>(m.material), s.materials.size());
    if (m.emission.is_emissive()) {
      emissive = true;
      EXPECT_TRUE(Near(m.emission.radiance, {170, 120, 40}));  // Ke of "light"
    }
  }
  EXPECT_TRUE(emissive);
}

TEST_F(SceneLoader, ObjShapeMaterialAndEmissionOverridesApply) {
  copy_cornell_box();
  const dl::SceneDescription s = dl::load_scene(write_scene(scene(R"(,
    "materials": {"grey": {"albedo": [0.2, 0.2, 0.2]}},
    "shapes": [{"type": "obj", "file": "meshes/CornellBox-Original.obj", "material": "grey",
                "emission": [1, 2, 3], "two_sided": true, "emission_exponent": 4}])")));
  ASSERT_FALSE(s.meshes.empty());
  ASSERT_FALSE(s.materials.empty());
  EXPECT_EQ(s.materials[0].name, "grey");
  for (const dl::TriangleMesh& m : s.meshes) {
    EXPECT_EQ(m.material, 0);
    EXPECT_TRUE(Near(m.emission.radiance, {1, 2, 3}));
    EXPECT_TRUE(m.emission.two_sided);
    EXPECT_FLOAT_EQ(m.emission.exponent, 4.0f);
  }
}

TEST_F(SceneLoader, ObjShapeZeroEmissionOverrideTurnsTheLightOff) {
  copy_cornell_box();
  const dl::SceneDescription s = dl::load_scene(write_scene(with_shapes(
      R"({"type": "obj", "file": "meshes/CornellBox-Original.obj", "emission": [0, 0, 0]})")));
  ASSERT_FALSE(s.meshes.empty());
  for (const dl::TriangleMesh& m : s.meshes) EXPECT_FALSE(m.emission.is_emissive());
}

// One triangle (0,0,0), (1,0,0), (0,1,0) and a perspective camera at (0, 1, 5) looking down -z
// with yfov 0.5 radians.
constexpr std::string_view kGltfWithCamera = R"({
  "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
  "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 1, 5]}],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]}],
  "bufferViews": [{"buffer": 0, "byteLength": 36}],
  "buffers": [{"byteLength": 36,
               "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}]
})";

TEST_F(SceneLoader, GltfShapeImportsAndItsCameraIsUsedWhenTheSceneSetsNone) {
  write(dir_ / "props.gltf", kGltfWithCamera);
  const dl::SceneDescription s = dl::load_scene(write_scene(R"({"directlight": 1,
      "shapes": [{"type": "gltf", "name": "props", "file": "props.gltf", "emission": [1, 1, 1]}]})"));
  ASSERT_EQ(s.meshes.size(), 1u);
  EXPECT_EQ(s.meshes[0].name, "props");
  EXPECT_EQ(s.meshes[0].indices.size(), 1u);
  EXPECT_TRUE(Near(s.meshes[0].emission.radiance, glm::vec3(1)));
  EXPECT_TRUE(Near(s.camera.position, {0, 1, 5}));
  EXPECT_TRUE(Near(glm::normalize(s.camera.look_at - s.camera.position), {0, 0, -1}));
  EXPECT_NEAR(s.camera.fov_y, 0.5f * 180.0f / 3.14159265f, 1e-4f);
}

TEST_F(SceneLoader, TheScenesCameraWinsOverAGltfCamera) {
  write(dir_ / "props.gltf", kGltfWithCamera);
  const dl::SceneDescription s =
      dl::load_scene(write_scene(with_shapes(R"({"type": "gltf", "file": "props.gltf"})")));
  EXPECT_TRUE(Near(s.camera.position, {0, 1, 3.5f}));
  EXPECT_FLOAT_EQ(s.camera.fov_y, 40.0f);
}

// ---------------------------------------------------------------------------------------------
// Files and versions

TEST_F(SceneLoader, MissingSceneFile) {
  EXPECT_TRUE(LoadFails(dir_ / "no_such_scene.json", "", "no such file"));
}

TEST_F(SceneLoader, SceneFileIsADirectory) {
  fs::create_directories(dir_ / "folder.json");
  EXPECT_TRUE(LoadFails(dir_ / "folder.json", "", "directory"));
}

TEST_F(SceneLoader, UnknownFileExtension) {
  const fs::path file = write(dir_ / "scene.txt", scene());
  EXPECT_TRUE(LoadFails(file, "", "extension"));
}

TEST_F(SceneLoader, InvalidJsonSyntax) {
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5],})", "", "invalid JSON"));
}

TEST_F(SceneLoader, TruncatedJson) {
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3)", "", "invalid JSON"));
}

TEST_F(SceneLoader, EmptyFile) { EXPECT_TRUE(Fails("", "", "invalid JSON")); }

TEST_F(SceneLoader, TopLevelIsNotAnObject) {
  EXPECT_TRUE(Fails("[1, 2, 3]", "(top level)", "object"));
}

TEST_F(SceneLoader, MissingVersionKey) {
  EXPECT_TRUE(Fails(R"({"camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]}})",
                    "directlight", "missing"));
}

TEST_F(SceneLoader, Version2) {
  EXPECT_TRUE(Fails(R"({"directlight": 2, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]}})",
                    "directlight", "version"));
}

TEST_F(SceneLoader, VersionAsString) {
  EXPECT_TRUE(Fails(R"({"directlight": "1", "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0]}})",
                    "directlight", "version"));
}

TEST_F(SceneLoader, MissingCamera) { EXPECT_TRUE(Fails(R"({"directlight": 1})", "camera", "missing")); }

// ---------------------------------------------------------------------------------------------
// Unknown keys

TEST_F(SceneLoader, UnknownTopLevelKey) {
  EXPECT_TRUE(Fails(scene(R"(, "shapez": [])"), "shapez", "unknown key"));
}

TEST_F(SceneLoader, UnknownCameraKey) {
  EXPECT_TRUE(Fails(R"({"directlight": 1,
      "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "fov": 40}})",
                    "camera.fov", "unknown key"));
}

TEST_F(SceneLoader, UnknownShapeKeyMisspeltEmission) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1},
      {"type": "sphere", "center": [0, 0, 0], "radius": 1, "emision": [10, 10, 10]})"),
                    "shapes[1].emision", "unknown key"));
}

TEST_F(SceneLoader, TwoSidedIsUnknownForSpheres) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1, "two_sided": true})"),
                    "shapes[0].two_sided", "unknown key"));
}

TEST_F(SceneLoader, UnknownMaterialKey) {
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"lamp": {"albedo": [0.5, 0.5, 0.5], "emision": [1, 1, 1]}})"),
                    "materials.lamp.emision", "unknown key"));
}

TEST_F(SceneLoader, UnknownTransformKey) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "transform": {"translation": [1, 0, 0]}})"),
                    "shapes[0].transform.translation", "unknown key"));
}

TEST_F(SceneLoader, UnknownSunKey) {
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1, 1, 1], "radius": 1})"),
                    "sun.radius", "unknown key"));
}

TEST_F(SceneLoader, UnknownAnimationAndTrackKeys) {
  EXPECT_TRUE(Fails(scene(R"(, "animation": {"frames": [1, 2], "fps": 24})"), "animation.fps",
                    "unknown key"));
  EXPECT_TRUE(Fails(scene(R"(, "animation": {"frames": [1, 2], "tracks": [
      {"target": "camera.fov_y", "keys": [[1, 40]], "interpolation": "linear"}]})"),
                    "animation.tracks[0].interpolation", "unknown key"));
}

// ---------------------------------------------------------------------------------------------
// Types and numbers

TEST_F(SceneLoader, StringWhereANumberIsExpected) {
  EXPECT_TRUE(Fails(R"({"directlight": 1,
      "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "fov_y": "40"}})",
                    "camera.fov_y", "expected a number"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, "0", 0], "radius": 1})"),
                    "shapes[0].center[1]", "expected a number"));
}

TEST_F(SceneLoader, NumberWhereAnArrayIsExpected) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1, "emission": 5})"),
                    "shapes[0].emission", "array"));
}

TEST_F(SceneLoader, ArrayOfTwoWhereThreeAreExpected) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0], "radius": 1})"),
                    "shapes[0].center", "3 numbers"));
}

TEST_F(SceneLoader, OtherWrongTypes) {
  EXPECT_TRUE(Fails(scene(R"(, "shapes": {"type": "sphere"})"), "shapes", "expected an array"));
  EXPECT_TRUE(Fails(with_shapes(R"([1, 2])"), "shapes[0]", "expected an object"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": 3})"), "shapes[0].type", "expected a string"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1, "name": 7})"),
                    "shapes[0].name", "expected a string"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "quad", "corner": [0, 0, 0], "edge1": [1, 0, 0],
                                    "edge2": [0, 1, 0], "two_sided": "yes"})"),
                    "shapes[0].two_sided", "expected a boolean"));
  EXPECT_TRUE(Fails(scene(R"(, "materials": [])"), "materials", "expected an object"));
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"m": 0.5})"), "materials.m", "expected an object"));
}

TEST_F(SceneLoader, NonFiniteNumberIsRefused) {
  // nlohmann::json refuses 1e999 in its parser (out_of_range.406) rather than producing infinity;
  // the loader must still report it as a dl::Error naming the file and the number.
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1e999})"), "",
                    "1e999"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "emission": [-1e999, 0, 0]})"),
                    "", "overflow"));
}

TEST_F(SceneLoader, NumberOverflowingFloatIsRefused) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1e39})"),
                    "shapes[0].radius", "finite"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "emission": [1, 1e39, 1]})"),
                    "shapes[0].emission[1]", "finite"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [-1e39, 0, 0], "radius": 1})"),
                    "shapes[0].center[0]", "finite"));
}

TEST_F(SceneLoader, IntegerOutOfRangeIsRefusedNotWrapped) {
  // 2^64 - 1 is an unsigned JSON integer; read as int64 it would wrap to -1, a valid frame.
  EXPECT_TRUE(Fails(scene(R"(, "animation": {"frames": [18446744073709551615, 48]})"),
                    "animation.frames[0]", "out of range"));
  EXPECT_TRUE(Fails(scene(R"(, "animation": {"frames": [1, 4294967296]})"), "animation.frames[1]",
                    "out of range"));
}

TEST_F(SceneLoader, NegativeRadiance) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1},
      {"type": "sphere", "center": [0, 0, 0], "radius": 1}, {"type": "sphere", "center": [0, 0, 0], "radius": 1},
      {"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "indices": [[0, 1, 2]],
       "emission": [-1, 0, 0]})"),
                    "shapes[3].emission", "must not be negative"));
}

TEST_F(SceneLoader, NegativeSunIrradiance) {
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1, -0.5, 1]})"),
                    "sun.irradiance", "negative"));
}

TEST_F(SceneLoader, NegativeEmissionExponent) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "emission": [1, 1, 1], "emission_exponent": -1})"),
                    "shapes[0].emission_exponent", ">= 0"));
}

TEST_F(SceneLoader, ZeroRadius) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 0})"),
                    "shapes[0].radius", "> 0"));
}

TEST_F(SceneLoader, NegativeRadius) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": -1})"),
                    "shapes[0].radius", "> 0"));
}

// ---------------------------------------------------------------------------------------------
// Shapes

TEST_F(SceneLoader, UnknownShapeType) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "cone", "center": [0, 0, 0]})"), "shapes[0].type",
                    "unknown shape type"));
}

TEST_F(SceneLoader, MissingShapeTypeAndRequiredKeys) {
  EXPECT_TRUE(Fails(with_shapes(R"({"center": [0, 0, 0], "radius": 1})"), "shapes[0].type", "missing"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0]})"), "shapes[0].radius",
                    "missing"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "indices": [[0, 1, 2]]})"),
                    "shapes[0].positions", "missing"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "quad", "corner": [0, 0, 0], "edge1": [1, 0, 0]})"),
                    "shapes[0].edge2", "missing"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj"})"), "shapes[0].file", "missing"));
}

TEST_F(SceneLoader, TriangleIndexOutOfRange) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                    "indices": [[0, 1, 2], [0, 1, 3]]})"),
                    "shapes[0].indices[1][2]", "out of range"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                    "indices": [[-1, 1, 2]]})"),
                    "shapes[0].indices[0][0]", "out of range"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                    "indices": [[0, 1, 18446744073709551615]]})"),
                    "shapes[0].indices[0][2]", "out of range"));
}

TEST_F(SceneLoader, MalformedTriangleIndices) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                    "indices": [[0, 1]]})"),
                    "shapes[0].indices[0]", "3 indices"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                    "indices": [[0, 1, 1.5]]})"),
                    "shapes[0].indices[0][2]", "integer"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "triangles", "positions": [], "indices": []})"),
                    "shapes[0].positions", "non-empty"));
}

TEST_F(SceneLoader, UnknownMaterialName) {
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"white": {"albedo": [0.7, 0.7, 0.7]}},
      "shapes": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "whte"}])"),
                    "shapes[0].material", "unknown material"));
}

TEST_F(SceneLoader, DuplicateShapeName) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "name": "ball", "center": [0, 0, 0], "radius": 1},
      {"type": "quad", "name": "ball", "corner": [0, 0, 0], "edge1": [1, 0, 0], "edge2": [0, 1, 0]})"),
                    "shapes[1].name", "duplicate"));
}

TEST_F(SceneLoader, NonUniformScaleOnASphere) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "transform": {"scale": [1, 2, 1]}})"),
                    "shapes[0].transform.scale", "uniform"));
}

TEST_F(SceneLoader, BadTransforms) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "transform": {"scale": 0}})"),
                    "shapes[0].transform.scale", "zero"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "transform": {"rotate": [0, 0, 0, 90]}})"),
                    "shapes[0].transform.rotate", "axis"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "transform": {"rotate": [0, 1, 0]}})"),
                    "shapes[0].transform.rotate", "expected"));
}

// ---------------------------------------------------------------------------------------------
// File references

TEST_F(SceneLoader, ObjPathEscapingTheSceneFolder) {
  write(root_ / "outside.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "../outside.obj"})"), "shapes[0].file",
                    "leaves the scene folder"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "meshes/../../outside.obj"})"),
                    "shapes[0].file", "leaves the scene folder"));
}

TEST_F(SceneLoader, GltfPathEscapingTheSceneFolder) {
  write(root_ / "outside.gltf", R"({"asset": {"version": "2.0"}})");
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "gltf", "file": "../outside.gltf"})"), "shapes[0].file",
                    "leaves the scene folder"));
}

TEST_F(SceneLoader, AbsolutePathsAreRefused) {
  const fs::path obj = write(root_ / "outside.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const fs::path gltf = write(root_ / "outside.gltf", R"({"asset": {"version": "2.0"}})");
  // Even an absolute path to a file inside the scene folder leaves the scene portable: refuse it.
  const fs::path inside = write(dir_ / "inside.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  // JSON strings: the paths have no characters that need escaping in the temp folder.
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": ")" + obj.generic_string() + "\"}"),
                    "shapes[0].file", "absolute path"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "gltf", "file": ")" + gltf.generic_string() + "\"}"),
                    "shapes[0].file", "absolute path"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": ")" + inside.generic_string() + "\"}"),
                    "shapes[0].file", "absolute path"));
}

TEST_F(SceneLoader, MissingReferencedFile) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "meshes/missing.obj"})"),
                    "shapes[0].file", "does not exist"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "gltf", "file": "missing.glb"})"), "shapes[0].file",
                    "does not exist"));
}

TEST_F(SceneLoader, EmptyReferencedPath) {
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": ""})"), "shapes[0].file", "empty"));
}

// ---------------------------------------------------------------------------------------------
// Camera

TEST_F(SceneLoader, FovYOutOfRange) {
  for (const char* fov : {"0", "180", "-10", "200"}) {
    EXPECT_TRUE(Fails(std::string(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5],
        "look_at": [0, 1, 0], "fov_y": )") + fov + "}}",
                      "camera.fov_y", "(0, 180)"))
        << fov;
  }
}

TEST_F(SceneLoader, ResolutionOutOfRange) {
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0],
                        "resolution": [0, 512]}})",
                    "camera.resolution[0]", "[1, 16384]"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0],
                        "resolution": [512, 16385]}})",
                    "camera.resolution[1]", "[1, 16384]"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0],
                        "resolution": [512.5, 512]}})",
                    "camera.resolution[0]", "integer"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0],
                        "resolution": [512]}})",
                    "camera.resolution", "[width, height]"));
}

TEST_F(SceneLoader, ResolutionLimitsAreInclusive) {
  const dl::SceneDescription s = dl::load_scene(write_scene(R"({"directlight": 1,
      "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "resolution": [1, 16384]}})"));
  EXPECT_EQ(s.camera.resolution, glm::ivec2(1, 16384));
}

TEST_F(SceneLoader, DegenerateCamera) {
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 0], "look_at": [0, 1, 0]}})",
                    "camera.look_at", "equals camera.position"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 0, 0], "look_at": [0, 1, 0]}})",
                    "camera.up", "parallel"));
  EXPECT_TRUE(Fails(R"({"directlight": 1,
      "camera": {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "up": [0, 0, 0]}})",
                    "camera.up", "zero"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"look_at": [0, 1, 0]}})", "camera.position",
                    "missing"));
}

// ---------------------------------------------------------------------------------------------
// Materials

TEST_F(SceneLoader, AlbedoAboveOne) {
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"white": {"albedo": [0.5, 1.01, 0.5]}})"),
                    "materials.white.albedo", "[0, 1]"));
}

TEST_F(SceneLoader, AlbedoPlusSpecularAboveOne) {
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"glossy": {"albedo": [0.5, 0.5, 0.5],
                                                        "specular": [0.2, 0.6, 0.2], "exponent": 10}})"),
                    "materials.glossy", "albedo + specular"));
}

TEST_F(SceneLoader, BadSpecularLobes) {
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"g": {"albedo": [0.5, 0.5, 0.5], "specular": [0.2, 0.2, 0.2]}})"),
                    "materials.g", "together"));
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"g": {"albedo": [0.5, 0.5, 0.5],
                                                   "specular": [0.2, 0.2, 0.2], "exponent": -1}})"),
                    "materials.g.exponent", ">= 0"));
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"g": {"albedo": [0.5, 0.5, 0.5],
                                                   "specular": [-0.2, 0.2, 0.2], "exponent": 1}})"),
                    "materials.g.specular", "negative"));
  EXPECT_TRUE(Fails(scene(R"(, "materials": {"g": {"specular": [0.2, 0.2, 0.2], "exponent": 1}})"),
                    "materials.g.albedo", "missing"));
}

// ---------------------------------------------------------------------------------------------
// Sun

TEST_F(SceneLoader, ZeroSunDirection) {
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 0, 0], "irradiance": [1, 1, 1]})"),
                    "sun.direction", "zero"));
}

TEST_F(SceneLoader, SunAngularDiameterOutOfRange) {
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1, 1, 1],
                                       "angular_diameter": -0.5})"),
                    "sun.angular_diameter", "[0, 180)"));
}

// ---------------------------------------------------------------------------------------------
// Animation

// A scene with a quad "lamp", a sphere "ball", a sun and the animation object `animation`.
std::string animated(std::string_view animation) {
  return scene(R"(, "shapes": [
      {"type": "quad", "name": "lamp", "corner": [0, 2, 0], "edge1": [1, 0, 0], "edge2": [0, 0, 1],
       "emission": [1, 1, 1]},
      {"type": "sphere", "name": "ball", "center": [0, 0, 0], "radius": 1}],
    "sun": {"direction": [0, 1, 0], "irradiance": [1, 1, 1]},
    "animation": )" + std::string(animation));
}

TEST_F(SceneLoader, AnimatedSceneLoads) {
  const dl::SceneDescription s = dl::load_scene(write_scene(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "lamp.translate", "keys": [[1, [0, 0, 0]], [10, [0, 1, 0]]]},
      {"target": "ball.translate", "keys": [[1, [0, 0, 0]]]},
      {"target": "ball.emission", "keys": [[1, [0, 0, 0]]]},
      {"target": "ball.center", "keys": [[1, [0, 0, 0]], [2.5, [1, 0, 0]]]}]})")));
  ASSERT_TRUE(s.animation.has_value());
  EXPECT_EQ(s.animation->tracks.size(), 4u);
  EXPECT_EQ(s.animation->tracks[3].target, dl::Track::Target::SphereCenter);
}

TEST_F(SceneLoader, AnimationTargetWithNoSuchShape) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "ghost.translate", "keys": [[1, [0, 0, 0]]]}]})"),
                    "animation.tracks[0].target", "unknown animation target"));
}

TEST_F(SceneLoader, AnimationTargetWithBadProperty) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "lamp.emission", "keys": [[1, [1, 1, 1]]]},
      {"target": "lamp.colour", "keys": [[1, [0, 0, 0]]]}]})"),
                    "animation.tracks[1].target", "unknown animation target"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.zoom", "keys": [[1, 2]]}]})"),
                    "animation.tracks[0].target", "unknown animation target"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [{"target": "lamp", "keys": [[1, 2]]}]})"),
                    "animation.tracks[0].target", "unknown animation target"));
}

TEST_F(SceneLoader, AnimationCenterOfANonSphere) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "lamp.center", "keys": [[1, [0, 0, 0]]]}]})"),
                    "animation.tracks[0].target", "unknown animation target"));
}

TEST_F(SceneLoader, AnimationOfTheSunWithoutASun) {
  EXPECT_TRUE(Fails(scene(R"(, "animation": {"frames": [1, 10], "tracks": [
      {"target": "sun.irradiance", "keys": [[1, [1, 1, 1]]]}]})"),
                    "animation.tracks[0].target", "no sun"));
}

TEST_F(SceneLoader, AnimationKeysNotIncreasing) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.fov_y", "keys": [[1, 40], [5, 45], [5, 50]]}]})"),
                    "animation.tracks[0].keys[2][0]", "increase"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.fov_y", "keys": [[5, 40], [2, 45]]}]})"),
                    "animation.tracks[0].keys[1][0]", "increase"));
}

TEST_F(SceneLoader, AnimationLastFrameBeforeFirst) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [10, 1]})"), "animation.frames", "before the first"));
}

TEST_F(SceneLoader, AnimationBadKeyValues) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "lamp.emission", "keys": [[1, [1, 1, 1]], [2, [0, -1, 0]]]}]})"),
                    "animation.tracks[0].keys[1][1]", "negative"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "sun.irradiance", "keys": [[1, [-1, 1, 1]]]}]})"),
                    "animation.tracks[0].keys[0][1]", "negative"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.fov_y", "keys": [[1, 40], [2, 180]]}]})"),
                    "animation.tracks[0].keys[1][1]", "(0, 180)"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.position", "keys": [[1, 40]]}]})"),
                    "animation.tracks[0].keys[0][1]", "array"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.position", "keys": [[1, [0, 1e999, 0]]]}]})"),
                    "", "1e999"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.position", "keys": [[1, [0, 1e39, 0]]]}]})"),
                    "animation.tracks[0].keys[0][1][1]", "finite"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [{"target": "camera.position", "keys": []}]})"),
                    "animation.tracks[0].keys", "non-empty"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "camera.position", "keys": [[1, [0, 1, 0], 3]]}]})"),
                    "animation.tracks[0].keys[0]", "[frame, value]"));
}

TEST_F(SceneLoader, AnimationZeroSunDirectionKey) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 10], "tracks": [
      {"target": "sun.direction", "keys": [[1, [0, 1, 0]], [5, [0, 0, 0]]]}]})"),
                    "animation.tracks[0].keys[1][1]", "zero"));
}

TEST_F(SceneLoader, AnimationFramesMustBeIntegers) {
  EXPECT_TRUE(Fails(animated(R"({"frames": [1.5, 10]})"), "animation.frames[0]", "integer"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1]})"), "animation.frames", "[first, last]"));
  EXPECT_TRUE(Fails(animated(R"({"tracks": []})"), "animation.frames", "missing"));
}

// ---------------------------------------------------------------------------------------------
// Hostile input (issue 15): each was a crash, a hang or a silently wrong image

TEST_F(SceneLoader, DuplicateKeysAreRefusedNamingTheKey) {
  // nlohmann keeps the last of two keys: the second "shapes" emptied the scene.
  EXPECT_TRUE(Fails(scene(R"(, "shapes": [{"type": "sphere", "center": [0, 0, 0], "radius": 1}],
                              "shapes": [])"),
                    "", "duplicate key 'shapes'"));
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 1, 3.5], "position": [0, 1, 2],
                        "look_at": [0, 1, 0]}})",
                    "", "duplicate key 'position'"));
}

TEST_F(SceneLoader, DeepNestingIsRefused) {
  const std::string deep = std::string(20000, '[') + std::string(20000, ']');
  EXPECT_TRUE(Fails(scene(R"(, "extra": )" + deep), "", "nested deeper than 256"));
  // 256 levels are fine as far as the parser goes (the unknown key is what is refused).
  const std::string ok = std::string(255, '[') + std::string(255, ']');
  EXPECT_TRUE(Fails(scene(R"(, "extra": )" + ok), "extra", "unknown key"));
}

TEST_F(SceneLoader, EchoedInputIsCutAndEscaped) {
  const std::string key = std::string(100000, 'k') + "\\nnext";  // a JSON escape: a newline
  const fs::path file = write_scene(scene(R"(, ")" + key + R"(": 1)"));
  try {
    dl::load_scene(file);
    FAIL() << "loaded";
  } catch (const dl::Error& e) {
    const std::string message = e.what();
    EXPECT_LT(message.size(), 400u) << message;
    EXPECT_NE(message.find("kkk..."), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  const fs::path named = write_scene(with_shapes(
      R"({"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "two\nlines"})"));

  try {
    dl::load_scene(named);
    FAIL() << "loaded";
  } catch (const dl::Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_NE(message.find("two\\nlines"), std::string::npos) << message;
  }
}

TEST_F(SceneLoader, SymlinkLoopsAndLongPathsAreDlErrors) {
  fs::create_symlink("loop_b.json", dir_ / "loop_a.json");
  fs::create_symlink("loop_a.json", dir_ / "loop_b.json");
  EXPECT_TRUE(LoadFails(dir_ / "loop_a.json", "", "cannot open file"));
  fs::create_symlink("loop_b.obj", dir_ / "loop_a.obj");
  fs::create_symlink("loop_a.obj", dir_ / "loop_b.obj");
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "loop_a.obj"})"), "shapes[0].file",
                    "cannot be resolved"));
  const std::string long_name(5000, 'a');
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": ")" + long_name + R"(.obj"})"),
                    "shapes[0].file", "aaa..."));
  try {  // the message names the file by its first 240 characters
    dl::load_scene(dir_ / (long_name + ".json"));
    ADD_FAILURE() << "loaded";
  } catch (const dl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("aaa...: cannot open file (File name too long)"), std::string::npos)
        << e.what();
  }
}

TEST_F(SceneLoader, FifosAreRefusedWithoutOpeningThem) {
  // Opening a FIFO blocks until a writer comes: this test would hang, not fail, without the fix.
  ASSERT_EQ(mkfifo((dir_ / "fifo.json").c_str(), 0600), 0);
  EXPECT_TRUE(LoadFails(dir_ / "fifo.json", "", "not a regular file"));
  ASSERT_EQ(mkfifo((dir_ / "fifo.obj").c_str(), 0600), 0);
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "fifo.obj"})"), "shapes[0].file",
                    "not a regular file"));
}

TEST_F(SceneLoader, SymlinkedFilesLeavingTheFolderAreRefused) {
  write(root_ / "outside.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  fs::create_symlink(root_ / "outside.obj", dir_ / "link.obj");
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "obj", "file": "link.obj"})"), "shapes[0].file",
                    "leaves the scene folder"));
  // A symlink that stays inside is followed.
  write(dir_ / "meshes" / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  fs::create_symlink("meshes/tri.obj", dir_ / "inside.obj");
  EXPECT_NO_THROW(dl::load_scene(write_scene(with_shapes(R"({"type": "obj", "file": "inside.obj"})"))));
}

TEST_F(SceneLoader, GeometryBeyondTheTraceableBoundIsRefused) {
  const std::string quad = R"({"type": "quad", "name": "lamp", "corner": [-1, 0, -1], "edge1": [0, 0, 2],
                               "edge2": [2, 0, 0], "emission": [1, 1, 1], "transform": {"scale": )";
  EXPECT_TRUE(Fails(with_shapes(quad + "1e20}}"), "shapes[0]", "traceable bound"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1e19})"),
                    "shapes[0]", "traceable bound"));
  EXPECT_NO_THROW(dl::load_scene(write_scene(with_shapes(quad + "1e3}}"))));
}

TEST_F(SceneLoader, RadiometryThatOverflowsIsRefused) {
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1e35, 1, 1]})"),
                    "sun.irradiance", "limit"));
  // 1e12 W m^-2 over the real sun's disc is a radiance of 1.5e16.
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1e12, 1, 1]})"),
                    "sun.irradiance", "radiance of"));
  EXPECT_TRUE(Fails(scene(R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1, 1, 1],
                                       "angular_diameter": 1e-20})"),
                    "sun.angular_diameter", "delta direction"));
  EXPECT_TRUE(Fails(with_shapes(R"({"type": "sphere", "center": [0, 0, 0], "radius": 1,
                                    "emission": [1e16, 0, 0]})"),
                    "shapes[0].emission", "limit"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 2], "tracks": [
      {"target": "sun.irradiance", "keys": [[1, [1, 1, 1]], [2, [1e35, 1, 1]]]}]})"),
                    "animation.tracks[0].keys[1][1]", "limit"));
  EXPECT_TRUE(Fails(animated(R"({"frames": [1, 2], "tracks": [
      {"target": "lamp.emission", "keys": [[1, [1, 1, 1]], [2, [1e20, 1, 1]]]}]})"),
                    "animation.tracks[0].keys[1][1]", "limit"));
  // The edges themselves are accepted.
  EXPECT_NO_THROW(dl::load_scene(write_scene(scene(
      R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1e10, 1, 1]})"))));
  EXPECT_NO_THROW(dl::load_scene(write_scene(scene(
      R"(, "sun": {"direction": [0, 1, 0], "irradiance": [1e5, 1, 1], "angular_diameter": 0.001})"))));
}

TEST_F(SceneLoader, StaticCameraBeyondTheTraceableBoundIsRefused) {
  EXPECT_TRUE(Fails(R"({"directlight": 1, "camera": {"position": [0, 0, 3e38], "look_at": [0, 1, 0]}})",
                    "camera.position", "traceable bound"));
}

}  // namespace
