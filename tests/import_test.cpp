// Tests of the OBJ and glTF importers (lib/src/importers.h): what a valid file turns into, and
// that each kind of broken file is refused with a message naming the file and the element.
// Every test writes its files into its own temporary folder.

#include "importers.h"

#include <directlight/animation.h>
#include <directlight/error.h>
#include <directlight/scene_loader.h>

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <tiny_gltf.h>

#include <glm/glm.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <memory>
#include <limits>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

// The repository's scenes/ folder (CMake defines DL_SOURCE_DIR for the tests).
#ifdef DL_SOURCE_DIR
#define DL_SCENES_DIR DL_SOURCE_DIR "/scenes"
#else
#define DL_SCENES_DIR "scenes"
#endif

namespace dl::detail {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, removed afterwards.
class ImportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name =
        std::string("dl_import_test_") + info->test_suite_name() + "_" + info->name();
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    dir_ = fs::temp_directory_path() / name;
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  fs::path write(const std::string& name, const std::vector<unsigned char>& bytes) const {
    return write(name, std::string(bytes.begin(), bytes.end()));
  }

  fs::path dir_;
};

// Runs `load`, which must throw dl::Error whose message contains every one of `parts`.
void expect_error(const std::function<void()>& load, std::initializer_list<std::string> parts) {
  try {
    load();
    ADD_FAILURE() << "no dl::Error thrown";
  } catch (const Error& e) {
    const std::string message = e.what();
    for (const std::string& part : parts) {
      EXPECT_NE(message.find(part), std::string::npos)
          << "message \"" << message << "\" lacks \"" << part << "\"";
    }
  }
}

glm::vec3 normal(const TriangleMesh& mesh, size_t t) {
  const glm::uvec3 i = mesh.indices[t];
  return glm::cross(mesh.positions[i.y] - mesh.positions[i.x],
                    mesh.positions[i.z] - mesh.positions[i.x]);
}

void expect_near(const glm::vec3& a, const glm::vec3& b, float tolerance = 1e-5f) {
  EXPECT_NEAR(a.x, b.x, tolerance);
  EXPECT_NEAR(a.y, b.y, tolerance);
  EXPECT_NEAR(a.z, b.z, tolerance);
}

void expect_indices_in_range(const TriangleMesh& mesh) {
  for (const glm::uvec3& t : mesh.indices) {
    EXPECT_LT(t.x, mesh.positions.size());
    EXPECT_LT(t.y, mesh.positions.size());
    EXPECT_LT(t.z, mesh.positions.size());
  }
}

// ------------------------------------------------------------------------------------------------
// OBJ

constexpr const char* kObj = R"(# a triangle without material, a white quad, an emissive triangle
mtllib two.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 0 1 1
f 5 6 7
usemtl white
f 1 2 3 4
usemtl lamp
# relative indices: 5 7 6, so this one faces -z
f -3 -1 -2
)";

constexpr const char* kMtl = R"(newmtl white
  Kd 0.7 0.6 0.5   # inline comment
  Ke 0 0 0
newmtl lamp
  Kd 0 0 0
  Ke 17 12 4
)";

TEST_F(ImportTest, ObjTwoMaterialsOneEmissive) {
  write("two.mtl", kMtl);
  const ImportedScene scene = import_obj(write("two.obj", kObj));

  ASSERT_EQ(scene.materials.size(), 2u);
  EXPECT_EQ(scene.materials[0].name, "white");
  expect_near(scene.materials[0].albedo, {0.7f, 0.6f, 0.5f});
  EXPECT_EQ(scene.materials[1].name, "lamp");
  expect_near(scene.materials[1].albedo, {0.0f, 0.0f, 0.0f});
  EXPECT_FALSE(scene.camera);
  EXPECT_FALSE(scene.sun);

  // One mesh per material used, the faces without material first.
  ASSERT_EQ(scene.meshes.size(), 3u);
  const TriangleMesh& none = scene.meshes[0];
  const TriangleMesh& white = scene.meshes[1];
  const TriangleMesh& lamp = scene.meshes[2];
  EXPECT_EQ(none.material, -1);
  EXPECT_EQ(white.material, 0);
  EXPECT_EQ(lamp.material, 1);
  for (const TriangleMesh& m : scene.meshes) {
    EXPECT_EQ(m.name, "");
    expect_indices_in_range(m);
  }

  // Re-indexed per mesh: the quad keeps its 4 vertices and becomes 2 triangles facing +z.
  EXPECT_EQ(none.indices.size(), 1u);
  EXPECT_EQ(none.positions.size(), 3u);
  ASSERT_EQ(white.indices.size(), 2u);
  EXPECT_EQ(white.positions.size(), 4u);
  EXPECT_GT(normal(white, 0).z, 0.0f);
  EXPECT_GT(normal(white, 1).z, 0.0f);
  EXPECT_FALSE(white.emission.is_emissive());

  // Ke is the emitted radiance; the OBJ's winding (5 7 6) gives the front.
  ASSERT_EQ(lamp.indices.size(), 1u);
  expect_near(lamp.emission.radiance, {17.0f, 12.0f, 4.0f});
  EXPECT_FALSE(lamp.emission.two_sided);
  EXPECT_LT(normal(lamp, 0).z, 0.0f);
  const glm::uvec3 t = lamp.indices[0];
  expect_near(lamp.positions[t.x], {0, 0, 1});
  expect_near(lamp.positions[t.y], {0, 1, 1});
  expect_near(lamp.positions[t.z], {1, 0, 1});
}

TEST_F(ImportTest, ObjCornellBox) {
  const fs::path file = fs::path(DL_SCENES_DIR) / "cornell-box-original/CornellBox-Original.obj";
  ASSERT_TRUE(fs::exists(file)) << file;
  const ImportedScene scene = import_obj(file);

  // 8 materials, each used: 18 quads, 36 triangles in all.
  ASSERT_EQ(scene.materials.size(), 8u);
  ASSERT_EQ(scene.meshes.size(), 8u);
  size_t triangles = 0;
  const TriangleMesh* light = nullptr;
  for (const TriangleMesh& m : scene.meshes) {
    ASSERT_GE(m.material, 0);
    expect_indices_in_range(m);
    triangles += m.indices.size();
    const Material& material = scene.materials[static_cast<size_t>(m.material)];
    if (material.name == "light") {
      light = &m;
    } else {
      EXPECT_FALSE(m.emission.is_emissive()) << material.name;
    }
    if (material.name == "leftWall") expect_near(material.albedo, {0.63f, 0.065f, 0.05f});
    if (material.name == "floor") expect_near(material.albedo, {0.725f, 0.71f, 0.68f});
  }
  EXPECT_EQ(triangles, 36u);

  // The luminaire: one quad at y = 1.98 facing down, Ke 170 120 40.
  ASSERT_NE(light, nullptr);
  expect_near(light->emission.radiance, {170.0f, 120.0f, 40.0f});
  ASSERT_EQ(light->indices.size(), 2u);
  EXPECT_EQ(light->positions.size(), 4u);
  for (const glm::vec3& p : light->positions) EXPECT_FLOAT_EQ(p.y, 1.98f);
  for (size_t t = 0; t < 2; ++t) EXPECT_LT(normal(*light, t).y, 0.0f);
  EXPECT_TRUE(scene.warnings.empty());
}

TEST_F(ImportTest, ObjMissingFile) {
  expect_error([&] { import_obj(dir_ / "absent.obj"); }, {"absent.obj", "cannot open file"});
}

TEST_F(ImportTest, ObjNanVertex) {
  const fs::path file = write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"nan.obj", "line 2", "v: 'nan' is not a finite number"});
}

TEST_F(ImportTest, ObjNegativeKe) {
  write("neg.mtl", "newmtl m\nKd 0.5 0.5 0.5\nKe 1 -2 3\n");
  const fs::path file =
      write("neg.obj", "mtllib neg.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"neg.mtl", "line 3", "Ke", "negative"});
}

TEST_F(ImportTest, ObjBadKd) {
  // tinyobjloader would read "Kd nan ..." as 0 and "Kd 0.5" as (0.5, 0, 0); both are refused.
  write("nan.mtl", "newmtl m\nKd nan 0.5 0.5\n");
  write("one.mtl", "newmtl m\nKd 0.5\n");
  write("big.mtl", "newmtl m\nKd 1.5 0.5 0.5\n");
  const std::string body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n";
  expect_error([&] { import_obj(write("a.obj", "mtllib nan.mtl\n" + body)); },
               {"nan.mtl", "line 2", "Kd", "not a finite number"});
  expect_error([&] { import_obj(write("b.obj", "mtllib one.mtl\n" + body)); },
               {"one.mtl", "line 2", "Kd", "three numbers"});
  expect_error([&] { import_obj(write("c.obj", "mtllib big.mtl\n" + body)); },
               {"big.mtl", "line 2", "Kd", "above 1"});
}

TEST_F(ImportTest, ObjFaceIndexOutOfRange) {
  // tinyobjloader keeps positive indices past the last vertex; both directions are refused.
  const fs::path high = write("high.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  expect_error([&] { import_obj(high); }, {"high.obj", "line 4", "vertex index 4 is out of range"});
  // A face may not refer to a vertex defined below it.
  const fs::path ahead = write("ahead.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3 4 5\nv 0 1 0\nv 1 1 0\n");
  expect_error([&] { import_obj(ahead); },
               {"ahead.obj", "line 3", "vertex index 3 is out of range"});
  const fs::path low = write("low.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
  expect_error([&] { import_obj(low); }, {"low.obj", "line 3", "vertex index -3 is out of range"});
}

TEST_F(ImportTest, ObjUndefinedMaterial) {
  const fs::path file =
      write("undef.obj", "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"undef.obj", "line 5", "usemtl red"});
}

TEST_F(ImportTest, ObjMtllibLeavesFolder) {
  write("outside.mtl", "newmtl m\nKd 0.5 0.5 0.5\n");
  const fs::path file =
      write("sub/esc.obj", "mtllib ../outside.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"esc.obj", "mtllib ../outside.mtl", "leaves"});
}

// ------------------------------------------------------------------------------------------------
// glTF written by tinygltf itself

template <typename T>
void append(std::vector<unsigned char>* bytes, const std::vector<T>& values) {
  const size_t at = bytes->size();
  bytes->resize(at + values.size() * sizeof(T));
  std::memcpy(bytes->data() + at, values.data(), values.size() * sizeof(T));
}

// A triangle (0,0,0) (1,0,0) (0,1,0) facing +z, instanced by two nodes, a lines primitive, a camera
// and a directional light:
//   node 0: rotation 90 deg about +y, parent of node 1
//   node 1: translation (1,0,0), scale 2, mesh 0 (triangle, emissive material 0)
//   node 2: scale (-1,1,1), mesh 0 again: mirrored
//   node 3: translation (0,1,5), rotation 90 deg about +y, camera 0
//   node 4: rotation -90 deg about +x, directional light 0
tinygltf::Model test_model() {
  tinygltf::Model model;
  std::vector<unsigned char> data;
  append(&data, std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0});  // 36 bytes of positions
  append(&data, std::vector<uint16_t>{0, 1, 2, 0});              // 3 indices + padding
  tinygltf::Buffer buffer;
  buffer.data = data;
  model.buffers.push_back(buffer);

  tinygltf::BufferView positions;
  positions.buffer = 0;
  positions.byteOffset = 0;
  positions.byteLength = 36;
  tinygltf::BufferView indices;
  indices.buffer = 0;
  indices.byteOffset = 36;
  indices.byteLength = 6;
  model.bufferViews = {positions, indices};

  tinygltf::Accessor pa;
  pa.bufferView = 0;
  pa.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  pa.count = 3;
  pa.type = TINYGLTF_TYPE_VEC3;
  pa.minValues = {0, 0, 0};
  pa.maxValues = {1, 1, 0};
  tinygltf::Accessor ia;
  ia.bufferView = 1;
  ia.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  ia.count = 3;
  ia.type = TINYGLTF_TYPE_SCALAR;
  model.accessors = {pa, ia};

  tinygltf::Primitive triangle;
  triangle.attributes["POSITION"] = 0;
  triangle.indices = 1;
  triangle.material = 0;
  triangle.mode = TINYGLTF_MODE_TRIANGLES;
  tinygltf::Primitive lines = triangle;
  lines.mode = TINYGLTF_MODE_LINE;
  tinygltf::Mesh mesh;
  mesh.primitives = {triangle, lines};
  model.meshes.push_back(mesh);

  tinygltf::Material lamp;
  lamp.name = "lamp";
  lamp.pbrMetallicRoughness.baseColorFactor = {0.8, 0.6, 0.4, 1.0};
  lamp.emissiveFactor = {1.0, 0.5, 0.25};
  lamp.doubleSided = true;
  lamp.extensions["KHR_materials_emissive_strength"] =
      tinygltf::Value(tinygltf::Value::Object{{"emissiveStrength", tinygltf::Value(4.0)}});
  model.materials.push_back(lamp);
  model.extensionsUsed.push_back("KHR_materials_emissive_strength");

  tinygltf::Camera camera;
  camera.type = "perspective";
  camera.perspective.yfov = 0.8;
  camera.perspective.aspectRatio = 1.5;
  camera.perspective.znear = 0.1;
  model.cameras.push_back(camera);

  tinygltf::Light sun;
  sun.type = "directional";
  sun.color = {1.0, 0.9, 0.8};
  sun.intensity = 1000.0;
  model.lights.push_back(sun);

  const double h = std::sqrt(0.5);
  model.nodes.resize(5);
  model.nodes[0].rotation = {0, h, 0, h};  // x y z w
  model.nodes[0].children = {1};
  model.nodes[1].translation = {1, 0, 0};
  model.nodes[1].scale = {2, 2, 2};
  model.nodes[1].mesh = 0;
  model.nodes[2].scale = {-1, 1, 1};
  model.nodes[2].mesh = 0;
  model.nodes[3].translation = {0, 1, 5};
  model.nodes[3].rotation = {0, h, 0, h};
  model.nodes[3].camera = 0;
  model.nodes[4].rotation = {-h, 0, 0, h};
  model.nodes[4].extensions["KHR_lights_punctual"] =
      tinygltf::Value(tinygltf::Value::Object{{"light", tinygltf::Value(0)}});

  tinygltf::Scene scene;
  scene.nodes = {0, 2, 3, 4};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  return model;
}

enum class Layout { kEmbedded, kExternal, kBinary };

void PrintTo(Layout layout, std::ostream* out) {
  *out << (layout == Layout::kEmbedded   ? "embedded"
           : layout == Layout::kExternal ? "external .bin"
                                         : ".glb");
}

class GltfWrittenTest : public ImportTest, public ::testing::WithParamInterface<Layout> {};

TEST_P(GltfWrittenTest, ImportsTransformsMaterialsCameraSun) {
  const Layout layout = GetParam();
  const fs::path file = dir_ / (layout == Layout::kBinary ? "scene.glb" : "scene.gltf");
  tinygltf::TinyGLTF writer;
  const tinygltf::Model model = test_model();
  ASSERT_TRUE(writer.WriteGltfSceneToFile(&model, file.string(), false, layout == Layout::kEmbedded,
                                          true, layout == Layout::kBinary));
  EXPECT_EQ(fs::exists(dir_ / "scene.bin"), layout == Layout::kExternal);

  const ImportedScene scene = import_gltf(file);

  ASSERT_EQ(scene.materials.size(), 1u);
  EXPECT_EQ(scene.materials[0].name, "lamp");
  expect_near(scene.materials[0].albedo, {0.8f, 0.6f, 0.4f});

  // Two instances of the triangle; the lines primitive is skipped with a warning.
  ASSERT_EQ(scene.meshes.size(), 2u);
  bool warned = false;
  for (const std::string& w : scene.warnings) {
    warned =
        warned || w.find("1 mesh primitive(s) of a mode other than TRIANGLES") != std::string::npos;
  }
  EXPECT_TRUE(warned);

  // Node 1 under node 0: rotate_y(90) * translate(1,0,0) * scale(2), so (1,0,0) -> (2,0,0) ->
  // (3,0,0) -> (0,0,-3), and the +z normal turns to +x.
  const TriangleMesh& a = scene.meshes[0];
  ASSERT_EQ(a.positions.size(), 3u);
  ASSERT_EQ(a.indices.size(), 1u);
  expect_near(a.positions[0], {0.0f, 0.0f, -1.0f});
  expect_near(a.positions[1], {0.0f, 0.0f, -3.0f});
  expect_near(a.positions[2], {0.0f, 2.0f, -1.0f});
  const glm::vec3 na = glm::normalize(normal(a, 0));
  expect_near(na, {1.0f, 0.0f, 0.0f});
  EXPECT_EQ(a.material, 0);
  expect_near(a.emission.radiance, {4.0f, 2.0f, 1.0f});
  EXPECT_TRUE(a.emission.two_sided);

  // Node 2 mirrors x: the vertex (1,0,0) lands on (-1,0,0), and the winding is flipped so the
  // front stays +z (a mirror in x does not move the z side).
  const TriangleMesh& b = scene.meshes[1];
  ASSERT_EQ(b.positions.size(), 3u);
  expect_near(b.positions[1], {-1.0f, 0.0f, 0.0f});
  EXPECT_GT(normal(b, 0).z, 0.0f);

  // The camera at (0,1,5) turned 90 deg about +y looks down -x; yfov 0.8 rad; aspect 1.5.
  ASSERT_TRUE(scene.camera);
  expect_near(scene.camera->position, {0.0f, 1.0f, 5.0f});
  expect_near(scene.camera->look_at, {-1.0f, 1.0f, 5.0f});
  expect_near(scene.camera->up, {0.0f, 1.0f, 0.0f});
  EXPECT_NEAR(scene.camera->fov_y, 0.8f * 180.0f / 3.14159265f, 1e-4f);
  EXPECT_EQ(scene.camera->resolution, glm::ivec2(768, 512));

  // The light shines down its -z; turned -90 deg about +x, its +z points up: the sun is overhead.
  ASSERT_TRUE(scene.sun);
  expect_near(scene.sun->direction, {0.0f, 1.0f, 0.0f});
  expect_near(scene.sun->irradiance, {1000.0f, 900.0f, 800.0f}, 1e-3f);
  EXPECT_EQ(scene.sun->angular_diameter, 0.0f);
}

INSTANTIATE_TEST_SUITE_P(Layouts, GltfWrittenTest,
                         ::testing::Values(Layout::kEmbedded, Layout::kExternal, Layout::kBinary),
                         [](const ::testing::TestParamInfo<Layout>& param) {
                           switch (param.param) {
                             case Layout::kEmbedded:
                               return std::string("Embedded");
                             case Layout::kExternal:
                               return std::string("ExternalBin");
                             case Layout::kBinary:
                               return std::string("Glb");
                           }
                           return std::string();
                         });

// ------------------------------------------------------------------------------------------------
// glTF node animations, written by tinygltf

// Appends `values` to the model's only buffer as a bufferView and an accessor; returns the
// accessor's index.
template <typename T>
int add_accessor(tinygltf::Model* model, const std::vector<T>& values, int component_type,
                 int type, size_t count) {
  if (model->buffers.empty()) model->buffers.emplace_back();
  std::vector<unsigned char>& data = model->buffers[0].data;
  while (data.size() % 4) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = values.size() * sizeof(T);
  append(&data, values);
  model->bufferViews.push_back(view);
  tinygltf::Accessor accessor;
  accessor.bufferView = static_cast<int>(model->bufferViews.size() - 1);
  accessor.componentType = component_type;
  accessor.type = type;
  accessor.count = count;
  model->accessors.push_back(accessor);
  return static_cast<int>(model->accessors.size() - 1);
}

// The accessors of the animated model, by what they hold.
struct AnimatedAccessors {
  int times3 = -1;        // 0, 1, 2 s
  int times2 = -1;        // 0, 1 s
  int translations = -1;  // (0,0,0) (2,0,0) (2,4,0)
  int rotations_z = -1;   // identity, 90 and 180 degrees about +z
  int rotations_x = -1;   // identity, 90 and 180 degrees about +x
  int scales = -1;        // (1,1,1) (-1,1,1)
  int cubic = -1;         // CUBICSPLINE translations of 2 keys
};

void add_channel(tinygltf::Animation* animation, int node, const std::string& path, int input,
                 int output, const std::string& interpolation = "LINEAR") {
  tinygltf::AnimationSampler sampler;
  sampler.input = input;
  sampler.output = output;
  sampler.interpolation = interpolation;
  animation->samplers.push_back(sampler);
  tinygltf::AnimationChannel channel;
  channel.sampler = static_cast<int>(animation->samplers.size() - 1);
  channel.target_node = node;
  channel.target_path = path;
  animation->channels.push_back(channel);
}

// The triangle (0,0,0) (1,0,0) (0,1,0) on these nodes, animated by animations[0]:
//   node 0: static scale 2 (and a static translation the animation overrides); LINEAR translation
//   node 1: LINEAR rotation about +z
//   node 5: static translation (0,0,-10), parent of node 2
//   node 2: no mesh; LINEAR translation; parent of node 3
//   node 3: static translation (0,0,1), a mesh, parent of node 4
//   node 4: LINEAR rotation about +z
//   node 6: STEP translation
//   node 7: static translation (0,5,0), not animated
//   node 8: the camera; LINEAR translation
//   node 9: the directional light; LINEAR rotation about +x
//   node 10: LINEAR scale from 1 to -1 in x (a mirror at the end)
//   node 11: CUBICSPLINE translation
// The meshes come out in the order of nodes 0, 1, 3, 4, 6, 7, 10, 11.
tinygltf::Model animated_model(AnimatedAccessors* out = nullptr) {
  tinygltf::Model model;
  AnimatedAccessors a;
  const int positions = add_accessor(&model, std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0},
                                     TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3);
  const int indices = add_accessor(&model, std::vector<uint16_t>{0, 1, 2},
                                   TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, 3);
  a.times3 = add_accessor(&model, std::vector<float>{0, 1, 2}, TINYGLTF_COMPONENT_TYPE_FLOAT,
                          TINYGLTF_TYPE_SCALAR, 3);
  a.times2 = add_accessor(&model, std::vector<float>{0, 1}, TINYGLTF_COMPONENT_TYPE_FLOAT,
                          TINYGLTF_TYPE_SCALAR, 2);
  a.translations = add_accessor(&model, std::vector<float>{0, 0, 0, 2, 0, 0, 2, 4, 0},
                                TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3);
  const float h = std::sqrt(0.5f);
  a.rotations_z = add_accessor(&model, std::vector<float>{0, 0, 0, 1, 0, 0, h, h, 0, 0, 1, 0},
                               TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, 3);
  a.rotations_x = add_accessor(&model, std::vector<float>{0, 0, 0, 1, h, 0, 0, h, 1, 0, 0, 0},
                               TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, 3);
  a.scales = add_accessor(&model, std::vector<float>{1, 1, 1, -1, 1, 1},
                          TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 2);
  // Per key: in-tangent, value, out-tangent. Key 0: value 0, out-tangent (2,0,0); key 1: in-tangent
  // (0,4,0), value (1,0,0). The other tangents do not matter between the keys.
  a.cubic = add_accessor(&model,
                         std::vector<float>{9, 9, 9, 0, 0, 0, 2, 0, 0, 0, 4, 0, 1, 0, 0, 9, 9, 9},
                         TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 6);
  model.buffers[0].data.resize((model.buffers[0].data.size() + 3) / 4 * 4);

  tinygltf::Primitive triangle;
  triangle.attributes["POSITION"] = positions;
  triangle.indices = indices;
  triangle.mode = TINYGLTF_MODE_TRIANGLES;
  tinygltf::Mesh mesh;
  mesh.primitives = {triangle};
  model.meshes.push_back(mesh);

  tinygltf::Camera camera;
  camera.type = "perspective";
  camera.perspective.yfov = 0.8;
  camera.perspective.znear = 0.1;
  model.cameras.push_back(camera);
  tinygltf::Light sun;
  sun.type = "directional";
  sun.intensity = 100.0;
  model.lights.push_back(sun);

  model.nodes.resize(12);
  model.nodes[0].translation = {9, 9, 9};
  model.nodes[0].scale = {2, 2, 2};
  model.nodes[5].translation = {0, 0, -10};
  model.nodes[5].children = {2};
  model.nodes[2].children = {3};
  model.nodes[3].translation = {0, 0, 1};
  model.nodes[3].children = {4};
  model.nodes[7].translation = {0, 5, 0};
  model.nodes[8].camera = 0;
  model.nodes[9].extensions["KHR_lights_punctual"] =
      tinygltf::Value(tinygltf::Value::Object{{"light", tinygltf::Value(0)}});
  for (int n : {0, 1, 3, 4, 6, 7, 10, 11}) model.nodes[static_cast<size_t>(n)].mesh = 0;
  model.extensionsUsed.push_back("KHR_lights_punctual");

  tinygltf::Animation animation;
  animation.name = "move";
  add_channel(&animation, 0, "translation", a.times3, a.translations);
  add_channel(&animation, 1, "rotation", a.times3, a.rotations_z);
  add_channel(&animation, 2, "translation", a.times3, a.translations);
  add_channel(&animation, 4, "rotation", a.times3, a.rotations_z);
  add_channel(&animation, 6, "translation", a.times3, a.translations, "STEP");
  add_channel(&animation, 8, "translation", a.times3, a.translations);
  add_channel(&animation, 9, "rotation", a.times3, a.rotations_x);
  add_channel(&animation, 10, "scale", a.times2, a.scales);
  add_channel(&animation, 11, "translation", a.times2, a.cubic, "CUBICSPLINE");
  model.animations.push_back(animation);

  tinygltf::Scene scene;
  scene.nodes = {0, 1, 5, 6, 7, 8, 9, 10, 11};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  if (out) *out = a;
  return model;
}

class GltfAnimationTest : public ImportTest {
 protected:
  fs::path write_model(const tinygltf::Model& model, const std::string& name = "anim.gltf") {
    const fs::path file = dir_ / name;
    tinygltf::TinyGLTF writer;
    EXPECT_TRUE(writer.WriteGltfSceneToFile(&model, file.string(), false, true, true, false));
    return file;
  }

  // The float `index` of the accessor's data, to break.
  static float& value(tinygltf::Model& model, int accessor, size_t index) {
    const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(accessor)];
    const tinygltf::BufferView& v = model.bufferViews[static_cast<size_t>(a.bufferView)];
    return reinterpret_cast<float*>(model.buffers[0].data.data() + v.byteOffset)[index];
  }
};

constexpr float kPiF = 3.14159265358979f;

// What the animated model's vertex (1,0,0) of each mesh, the camera and the sun are at glTF time t.
struct AnimatedPose {
  std::vector<glm::vec3> vertex;  // per mesh, in the order of animated_model's comment
  glm::vec3 camera;
  glm::vec3 sun;
};

AnimatedPose expected_pose(double t) {
  const float c = static_cast<float>(std::clamp(t, 0.0, 2.0));
  const glm::vec3 translation = c <= 1.0f ? glm::vec3(2 * c, 0, 0) : glm::vec3(2, 4 * (c - 1), 0);
  const glm::vec3 step = c < 1.0f ? glm::vec3(0) : c < 2.0f ? glm::vec3(2, 0, 0) : glm::vec3(2, 4, 0);
  const float angle = kPiF / 2 * c;  // slerp: uniform angular speed
  const glm::vec3 turned(std::cos(angle), std::sin(angle), 0);
  const float sx = 1.0f - 2.0f * std::min(c, 1.0f);
  // Hermite between (0,0,0) and (1,0,0) with out-tangent (2,0,0) and in-tangent (0,4,0).
  const float u = std::min(c, 1.0f);
  const glm::vec3 cubic = (-2 * u * u * u + 3 * u * u) * glm::vec3(1, 0, 0) +
                          (u * u * u - 2 * u * u + u) * glm::vec3(2, 0, 0) +
                          (u * u * u - u * u) * glm::vec3(0, 4, 0);
  AnimatedPose pose;
  pose.vertex = {glm::vec3(2, 0, 0) + translation,
                 turned,
                 glm::vec3(1, 0, -9) + translation,
                 turned + glm::vec3(0, 0, -9) + translation,
                 glm::vec3(1, 0, 0) + step,
                 glm::vec3(1, 5, 0),
                 glm::vec3(sx, 0, 0),
                 glm::vec3(1, 0, 0) + cubic};
  pose.camera = translation;
  pose.sun = glm::vec3(0, -std::sin(angle), std::cos(angle));
  return pose;
}

TEST_F(GltfAnimationTest, ImportKeepsAnimatedNodesInTheirOwnSpace) {
  const ImportedScene scene = import_gltf(write_model(animated_model()));
  ASSERT_EQ(scene.meshes.size(), 8u);
  EXPECT_DOUBLE_EQ(scene.animation_seconds, 2.0);
  for (size_t m = 0; m < scene.meshes.size(); ++m) {
    const TriangleMesh& mesh = scene.meshes[m];
    if (m == 5) {  // node 7: not animated, baked as ever
      EXPECT_FALSE(mesh.node_animation);
      expect_near(mesh.positions[1], {1, 5, 0});
      continue;
    }
    ASSERT_TRUE(mesh.node_animation) << m;
    expect_near(mesh.positions[1], {1, 0, 0});  // the node's own space
  }
  // The chain of node 4: nodes 2 (under the static node 5) and 4 are animated; node 3 is static
  // between them, nothing static below node 4.
  const NodeAnimation& chain = *scene.meshes[3].node_animation;
  EXPECT_NE(chain.source.find("anim.gltf: nodes[4]"), std::string::npos) << chain.source;
  ASSERT_EQ(chain.chain.size(), 2u);
  expect_near(glm::vec3(chain.chain[0].parent[3]), {0, 0, -10});
  expect_near(glm::vec3(chain.chain[1].parent[3]), {0, 0, 1});
  EXPECT_TRUE(chain.chain[0].translation_sampler && !chain.chain[0].rotation_sampler);
  EXPECT_TRUE(chain.chain[1].rotation_sampler && !chain.chain[1].translation_sampler);
  EXPECT_EQ(chain.below, glm::mat4(1.0f));
  // Node 3's chain: node 2, then node 3 itself static below it.
  const NodeAnimation& three = *scene.meshes[2].node_animation;
  ASSERT_EQ(three.chain.size(), 1u);
  expect_near(glm::vec3(three.below[3]), {0, 0, 1});
  ASSERT_TRUE(scene.camera && scene.camera->node_animation);
  ASSERT_TRUE(scene.sun && scene.sun->node_animation);
  for (const std::string& w : scene.warnings)
    EXPECT_EQ(w.find("animation"), std::string::npos) << w;
}

TEST_F(GltfAnimationTest, AtFrameEvaluatesTranslationRotationScaleAndChains) {
  const dl::SceneDescription description = dl::load_scene(write_model(animated_model()));
  ASSERT_EQ(description.meshes.size(), 8u);
  EXPECT_DOUBLE_EQ(description.gltf_animation_seconds, 2.0);
  // (frame, fps) -> glTF time (frame - 1) / fps; outside [0, 2] s the ends hold.
  const std::vector<std::pair<std::pair<double, double>, double>> cases = {
      {{1, 24}, 0.0},   {{7, 24}, 0.25},  {{13, 24}, 0.5},  {{7, 12}, 0.5},  {{25, 24}, 1.0},
      {{13, 12}, 1.0},  {{37, 24}, 1.5},  {{19, 12}, 1.5},  {{48, 24}, 47.0 / 24}, {{49, 24}, 2.0},
      {{-11, 24}, -0.5}, {{73, 24}, 3.0}, {{1000, 12}, 999.0 / 12}, {{4, 24}, 0.125}};
  for (const auto& [at, t] : cases) {
    const auto [frame, fps] = at;
    SCOPED_TRACE("frame " + std::to_string(frame) + " at " + std::to_string(fps) + " fps");
    const dl::SceneDescription f = dl::at_frame(description, frame, fps);
    const AnimatedPose pose = expected_pose(t);
    ASSERT_EQ(f.meshes.size(), 8u);
    for (size_t m = 0; m < f.meshes.size(); ++m) {
      SCOPED_TRACE("mesh " + std::to_string(m));
      EXPECT_FALSE(f.meshes[m].node_animation);
      expect_near(f.meshes[m].positions[1], pose.vertex[m]);
      // Vertex 0 is the node's origin, so the chain's translation shows there too.
      if (m == 1) expect_near(f.meshes[m].positions[0], {0, 0, 0});
    }
    EXPECT_FALSE(f.camera.node_animation);
    expect_near(f.camera.position, pose.camera);
    expect_near(f.camera.look_at, pose.camera + glm::vec3(0, 0, -1));
    expect_near(f.camera.up, {0, 1, 0});
    ASSERT_TRUE(f.sun);
    EXPECT_FALSE(f.sun->node_animation);
    expect_near(f.sun->direction, pose.sun);
  }
  // The description itself is left as it was.
  ASSERT_TRUE(description.meshes[0].node_animation);
  expect_near(description.meshes[0].positions[1], {1, 0, 0});
}

TEST_F(GltfAnimationTest, SlerpIsUniformInAngle) {
  // Between identity and 90 degrees about +z, a quarter of the way is 22.5 degrees (a normalized
  // lerp would give 21.6), halfway 45 degrees.
  const dl::SceneDescription description = dl::load_scene(write_model(animated_model()));
  const dl::SceneDescription quarter = dl::at_frame(description, 7, 24);
  expect_near(quarter.meshes[1].positions[1], {0.9238795f, 0.3826834f, 0});
  const dl::SceneDescription half = dl::at_frame(description, 13, 24);
  expect_near(half.meshes[1].positions[1], {0.7071068f, 0.7071068f, 0});
  expect_near(half.meshes[1].positions[2], {-0.7071068f, 0.7071068f, 0});
  // Between 90 and 180 degrees, halfway is 135.
  const dl::SceneDescription later = dl::at_frame(description, 37, 24);
  expect_near(later.meshes[1].positions[1], {-0.7071068f, 0.7071068f, 0});
}

TEST_F(GltfAnimationTest, StepHoldsEachKeyUntilTheNext) {
  const dl::SceneDescription description = dl::load_scene(write_model(animated_model()));
  const auto at = [&](double frame) { return dl::at_frame(description, frame, 24).meshes[4].positions[1]; };
  expect_near(at(1), {1, 0, 0});
  expect_near(at(24.9), {1, 0, 0});
  expect_near(at(25), {3, 0, 0});   // on key 1
  expect_near(at(48.9), {3, 0, 0});
  expect_near(at(49), {3, 4, 0});   // the last key
  expect_near(at(100), {3, 4, 0});
  expect_near(at(-100), {1, 0, 0});
}

TEST_F(GltfAnimationTest, MirroringScaleKeepsTheFront) {
  const dl::SceneDescription description = dl::load_scene(write_model(animated_model()));
  for (double frame : {1.0, 7.0, 25.0, 40.0}) {
    const dl::SceneDescription f = dl::at_frame(description, frame, 24);
    EXPECT_GT(normal(f.meshes[6], 0).z, 0.0f) << frame;
  }
  // Frame 13 (t = 0.5) has scale 0 in x: a degenerate triangle, which is allowed.
  const dl::SceneDescription flat = dl::at_frame(description, 13, 24);
  EXPECT_EQ(normal(flat.meshes[6], 0), glm::vec3(0.0f));
}

TEST_F(GltfAnimationTest, FrameRangeAndJsonAnimationBlock) {
  const fs::path gltf = write_model(animated_model());
  const dl::SceneDescription direct = dl::load_scene(gltf);
  EXPECT_EQ(dl::frame_range(direct, 24), std::make_pair(1, 49));
  EXPECT_EQ(dl::frame_range(direct, 12), std::make_pair(1, 25));
  EXPECT_EQ(dl::frame_range(direct, 10), std::make_pair(1, 21));
  EXPECT_EQ(dl::frame_range(direct), std::make_pair(1, 49));

  // In a JSON scene: the shape's transform applies on top of the node's matrix, the glTF camera
  // comes with its animation, and the animation block's first frame is glTF time 0.
  const fs::path json = write("scene.json", R"({"directlight": 1,
    "shapes": [{"type": "gltf", "name": "rig", "file": "anim.gltf",
                "transform": {"translate": [0, 0, 100]}}],
    "animation": {"frames": [10, 30]}})");
  const dl::SceneDescription scene = dl::load_scene(json);
  EXPECT_EQ(dl::frame_range(scene, 24), std::make_pair(10, 30));
  EXPECT_DOUBLE_EQ(scene.gltf_animation_seconds, 2.0);
  const dl::SceneDescription f = dl::at_frame(scene, 22, 24);  // t = 0.5 s
  const AnimatedPose pose = expected_pose(0.5);
  expect_near(f.meshes[0].positions[1], pose.vertex[0]);
  expect_near(f.meshes[0].transform.translate, {0, 0, 100});
  EXPECT_EQ(f.meshes[0].name, "rig");
  expect_near(f.camera.position, pose.camera);
  expect_near(dl::at_frame(scene, 10, 12).meshes[3].positions[1], expected_pose(0).vertex[3]);
  expect_near(dl::at_frame(scene, 16, 12).meshes[3].positions[1], expected_pose(0.5).vertex[3]);
}

TEST_F(GltfAnimationTest, AnimationsSharingANodePropertyDoNotPlayTogether) {
  AnimatedAccessors a;
  tinygltf::Model model = animated_model(&a);
  tinygltf::Animation run;  // node 0 again: ignored as a whole, node 7 stays static
  run.name = "run";
  add_channel(&run, 7, "translation", a.times3, a.translations);
  add_channel(&run, 0, "translation", a.times3, a.translations, "STEP");
  model.animations.push_back(run);
  tinygltf::Animation other;  // no shared property: plays; its weights channel is ignored
  add_channel(&other, 7, "rotation", a.times3, a.rotations_z);
  add_channel(&other, 7, "weights", a.times3, a.times3);
  model.animations.push_back(other);
  const ImportedScene scene = import_gltf(write_model(model));
  bool ignored = false;
  bool weights = false;
  for (const std::string& w : scene.warnings) {
    ignored = ignored || w.find("anim.gltf: animations[1] (\"run\") ignored: it animates "
                                "nodes[0].translation, as animations[0] does") != std::string::npos;
    weights = weights || w.find("1 animation channel(s) of morph target weights ignored") !=
                             std::string::npos;
  }
  EXPECT_TRUE(ignored);
  EXPECT_TRUE(weights);
  ASSERT_TRUE(scene.meshes[5].node_animation);  // node 7, rotated by animations[2]
  ASSERT_EQ(scene.meshes[5].node_animation->chain.size(), 1u);
  EXPECT_FALSE(scene.meshes[5].node_animation->chain[0].translation_sampler);
  EXPECT_TRUE(scene.meshes[5].node_animation->chain[0].rotation_sampler);
  // Node 0 plays animations[0]'s LINEAR translation, not the STEP one.
  EXPECT_EQ(scene.meshes[0].node_animation->chain[0].translation_sampler->interpolation,
            NodeAnimation::Sampler::Interpolation::Linear);
}

TEST_F(GltfAnimationTest, RefusesBrokenSamplers) {
  AnimatedAccessors a;
  const auto refused = [&](const std::function<void(tinygltf::Model&)>& breaking,
                           std::initializer_list<std::string> parts) {
    tinygltf::Model model = animated_model(&a);
    breaking(model);
    const fs::path file = write_model(model, "broken.gltf");
    expect_error([&] { import_gltf(file); }, parts);
  };
  const std::string sampler0 = "broken.gltf: animations[0].samplers[0]: ";
  refused([&](tinygltf::Model& m) { value(m, a.times3, 2) = 1.0f; },
          {sampler0 + "input accessors[2]: key times must increase", "element 2 (1 s)"});
  refused([&](tinygltf::Model& m) { value(m, a.times3, 0) = -1.0f; },
          {sampler0 + "input accessors[2] element 0 (-1) is not a time >= 0 seconds"});
  refused([&](tinygltf::Model& m) { value(m, a.times3, 1) = std::nanf(""); },
          {sampler0 + "input accessors[2] element 1", "is not a time"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[1].output = a.translations; },
          {"broken.gltf: animations[0].samplers[1]: output accessors[4] must be a float VEC4",
           "rotation"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[0].output = a.rotations_z; },
          {sampler0 + "output accessors[5] must be a float VEC3", "translation"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[0].input = a.translations; },
          {sampler0 + "input accessors[4] must be a float SCALAR accessor"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[7].input = a.times3; },
          {"animations[0].samplers[7]: output accessors[7] has 2 elements, but the 3 keys of "
           "input accessors[2] need 3"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[0].interpolation = "CUBICSPLINE"; },
          {sampler0 + "output accessors[4] has 3 elements", "need 9",
           "an in-tangent, a value and an out-tangent per key"});
  refused([&](tinygltf::Model& m) { m.animations[0].samplers[0].interpolation = "BEZIER"; },
          {sampler0.substr(0, sampler0.size() - 2) + ".interpolation: 'BEZIER' is not LINEAR"});
  refused([&](tinygltf::Model& m) { value(m, a.rotations_z, 4) = 2.0f; },
          {"animations[0].samplers[1]: output accessors[5] element 1 is not a unit quaternion"});
  refused([&](tinygltf::Model& m) { value(m, a.translations, 4) = INFINITY; },
          {sampler0 + "output accessors[4] element 1 is not finite"});
  refused([&](tinygltf::Model& m) { m.animations[0].channels[0].sampler = 99; },
          {"broken.gltf: animations[0].channels[0].sampler: refers to animations[0].samplers[99]"});
  refused([&](tinygltf::Model& m) { m.animations[0].channels[1].target_node = 40; },
          {"broken.gltf: animations[0].channels[1].target.node: refers to nodes[40]"});
  refused(
      [&](tinygltf::Model& m) {
        m.animations[0].channels.push_back(m.animations[0].channels[0]);
      },
      {"broken.gltf: animations[0].channels[9].target: animates nodes[0].translation, as "
       "channels[0] of the same animation does"});
  refused(
      [&](tinygltf::Model& m) {
        m.nodes[1].matrix = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
      },
      {"broken.gltf: nodes[1].matrix: the node is animated (animations[0].channels[1])"});
}

TEST_F(GltfAnimationTest, AtFrameRefusesABadFrameRate) {
  const dl::SceneDescription description = dl::load_scene(write_model(animated_model()));
  expect_error([&] { dl::at_frame(description, 1, 0); }, {"fps 0", "> 0"});
  expect_error([&] { dl::at_frame(description, 1, -24); }, {"fps -24"});
  expect_error([&] { dl::frame_range(description, std::nan("")); }, {"fps nan"});
  expect_error([&] { dl::at_frame(description, std::nan(""), 24); }, {"frame nan"});
}

TEST_F(GltfAnimationTest, DegenerateAnimatedCameraIsRefusedAtThatFrame) {
  AnimatedAccessors a;
  tinygltf::Model model = animated_model(&a);
  // The camera's scale in y goes from 1 to -1: 0 at t = 0.5, where up vanishes.
  const int flip_y = add_accessor(&model, std::vector<float>{1, 1, 1, 1, -1, 1},
                                  TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 2);
  add_channel(&model.animations[0], 8, "scale", a.times2, flip_y);
  const dl::SceneDescription description = dl::load_scene(write_model(model));
  EXPECT_NO_THROW(dl::at_frame(description, 1, 24));
  expect_error([&] { dl::at_frame(description, 13, 24); },
               {"anim.gltf: nodes[8]: at frame 13 (glTF time 0.5 s at 24 fps)", "camera"});
}

// ------------------------------------------------------------------------------------------------
// Broken glTF files, written by hand so that each breaks one rule

// The data of one triangle: 36 bytes of positions, 3 unsigned short indices, 2 bytes padding.
std::vector<unsigned char> triangle_data(float x0 = 0.0f, uint16_t i2 = 2) {
  std::vector<unsigned char> data;
  append(&data, std::vector<float>{x0, 0, 0, 1, 0, 0, 0, 1, 0});
  append(&data, std::vector<uint16_t>{0, 1, i2, 0});
  return data;
}

struct GltfJson {
  std::string buffer = R"("uri": "tri.bin", "byteLength": 44)";
  std::string index_view = R"({"buffer": 0, "byteOffset": 36, "byteLength": 6})";
  int position_count = 3;
  int position_type = TINYGLTF_COMPONENT_TYPE_FLOAT;
  std::string materials = "[]";
  std::string primitive_extra;
  std::string nodes = R"([{"mesh": 0}])";

  std::string text() const {
    return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": )" +
           nodes + R"(,
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1)" +
           primitive_extra + R"(}]}],
  "materials": )" +
           materials + R"(,
  "buffers": [{)" +
           buffer + R"(}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, )" +
           index_view + R"(],
  "accessors": [{"bufferView": 0, "componentType": )" +
           std::to_string(position_type) + R"(, "count": )" + std::to_string(position_count) +
           R"(, "type": "VEC3"},
                {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]})";
  }
};

// A GLB container of `json` and a BIN chunk of `bin`, each padded to 4 bytes.
std::vector<unsigned char> glb(std::string json, std::vector<unsigned char> bin) {
  while (json.size() % 4) json.push_back(' ');
  while (bin.size() % 4) bin.push_back(0);
  std::vector<unsigned char> out;
  const auto u32 = [&](uint32_t v) { append(&out, std::vector<uint32_t>{v}); };
  out.insert(out.end(), {'g', 'l', 'T', 'F'});
  u32(2);
  u32(static_cast<uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
  u32(static_cast<uint32_t>(json.size()));
  out.insert(out.end(), {'J', 'S', 'O', 'N'});
  out.insert(out.end(), json.begin(), json.end());
  u32(static_cast<uint32_t>(bin.size()));
  out.insert(out.end(), {'B', 'I', 'N', '\0'});
  out.insert(out.end(), bin.begin(), bin.end());
  return out;
}

TEST_F(ImportTest, GltfHandWrittenBaseline) {
  // The fixture the error tests below break one rule of at a time is itself valid.
  write("tri.bin", triangle_data());
  const ImportedScene scene = import_gltf(write("ok.gltf", GltfJson().text()));
  ASSERT_EQ(scene.meshes.size(), 1u);
  EXPECT_EQ(scene.meshes[0].positions.size(), 3u);
  EXPECT_EQ(scene.meshes[0].indices[0], glm::uvec3(0, 1, 2));
  EXPECT_EQ(scene.meshes[0].material, -1);

  GltfJson in_glb;
  in_glb.buffer = R"("byteLength": 44)";
  const ImportedScene binary = import_gltf(write("ok.glb", glb(in_glb.text(), triangle_data())));
  ASSERT_EQ(binary.meshes.size(), 1u);
  expect_near(binary.meshes[0].positions[2], {0.0f, 1.0f, 0.0f});
}

TEST_F(ImportTest, GltfMissingFile) {
  expect_error([&] { import_gltf(dir_ / "absent.gltf"); }, {"absent.gltf", "cannot open file"});
  expect_error([&] { import_gltf(dir_ / "absent.glb"); }, {"absent.glb", "cannot open file"});
}

TEST_F(ImportTest, GltfParseError) {
  const fs::path file = write("broken.gltf", R"({"asset": {"version": "2.0"}, "nodes": [)");
  expect_error([&] { import_gltf(file); }, {"broken.gltf", "parse error"});
}

TEST_F(ImportTest, GltfTruncatedGlb) {
  // The BIN chunk holds 24 bytes but the buffer claims 44.
  GltfJson json;
  json.buffer = R"("byteLength": 44)";
  std::vector<unsigned char> short_bin = triangle_data();
  short_bin.resize(24);
  const fs::path file = write("short.glb", glb(json.text(), short_bin));
  expect_error([&] { import_gltf(file); }, {"short.glb", "buffers[0]", "byteLength"});

  // A GLB cut off in the middle of its BIN chunk.
  std::vector<unsigned char> whole = glb(json.text(), triangle_data());
  whole.resize(whole.size() - 10);
  const fs::path cut = write("cut.glb", whole);
  expect_error([&] { import_gltf(cut); }, {"cut.glb", "GLB header", "truncated"});
}

TEST_F(ImportTest, GltfTruncatedExternalBin) {
  std::vector<unsigned char> data = triangle_data();
  data.resize(30);
  write("tri.bin", data);
  const fs::path file = write("short.gltf", GltfJson().text());
  expect_error([&] { import_gltf(file); }, {"short.gltf", "buffers[0]", "size mismatch"});
}

TEST_F(ImportTest, GltfBufferViewOutOfRange) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.index_view = R"({"buffer": 0, "byteOffset": 40, "byteLength": 6})";
  const fs::path file = write("view.gltf", json.text());
  expect_error([&] { import_gltf(file); },
               {"view.gltf: bufferViews[1]: extends past the end of buffers[0]"});
}

TEST_F(ImportTest, GltfAccessorOutOfRange) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.position_count = 4;  // 48 bytes from a 36-byte view
  const fs::path file = write("acc.gltf", json.text());
  expect_error([&] { import_gltf(file); },
               {"acc.gltf: accessors[0]: extends past the end of bufferViews[0]"});
}

TEST_F(ImportTest, GltfIndexOutOfRange) {
  write("tri.bin", triangle_data(0.0f, 3));  // index 3 of 3 vertices
  const fs::path file = write("index.gltf", GltfJson().text());
  expect_error([&] { import_gltf(file); },
               {"index.gltf", "accessors[1]", "index 3", "out of range"});
}

TEST_F(ImportTest, GltfBufferUriLeavesFolder) {
  // The file exists and has the right size: only its place is wrong.
  write("outside.bin", triangle_data());
  GltfJson json;
  json.buffer = R"("uri": "../outside.bin", "byteLength": 44)";
  const fs::path file = write("scene/esc.gltf", json.text());
  expect_error([&] { import_gltf(file); },
               {"esc.gltf: buffers[0].uri: path '../outside.bin' leaves the scene folder"});

  json.buffer = R"("uri": ")" + (dir_ / "outside.bin").string() + R"(", "byteLength": 44)";
  const fs::path absolute = write("scene/abs.gltf", json.text());
  expect_error([&] { import_gltf(absolute); },
               {"abs.gltf: buffers[0].uri: absolute path", "leaves the scene folder"});
}

TEST_F(ImportTest, GltfBufferNotLookedForInWorkingDirectory) {
  // tinygltf's own file lookup falls back to the working directory; the importer's does not.
  write("cwd/tri.bin", triangle_data());
  const fs::path file = write("scene/lost.gltf", GltfJson().text());
  const fs::path previous = fs::current_path();
  fs::current_path(dir_ / "cwd");
  std::string message;
  try {
    import_gltf(file);
  } catch (const Error& e) {
    message = e.what();
  }
  fs::current_path(previous);
  EXPECT_NE(message.find("lost.gltf: buffers[0]: File not found"), std::string::npos) << message;
}

TEST_F(ImportTest, GltfImageUriLeavesFolder) {
  // Textures are not read, but a scene must still not reach outside its folder.
  write("scene/tri.bin", triangle_data());
  write("outside.png", std::string("not read"));
  GltfJson json;
  std::string text = json.text();
  text.insert(text.rfind('}'), R"(, "images": [{"uri": "..%2Foutside.png"}])");
  const fs::path file = write("scene/img.gltf", text);
  expect_error([&] { import_gltf(file); },
               {"img.gltf: images[0].uri: path '../outside.png' leaves the scene folder"});
}

TEST_F(ImportTest, GltfNonFinitePosition) {
  write("tri.bin", triangle_data(std::numeric_limits<float>::quiet_NaN()));
  const fs::path file = write("nan.gltf", GltfJson().text());
  expect_error([&] { import_gltf(file); }, {"nan.gltf", "accessors[0]", "not a finite position"});
}

TEST_F(ImportTest, GltfPositionComponentType) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.position_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  const fs::path file = write("type.gltf", json.text());
  expect_error([&] { import_gltf(file); }, {"type.gltf", "accessors[0]", "float VEC3"});
}

TEST_F(ImportTest, GltfNegativeEmission) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.materials = R"([{"emissiveFactor": [0.5, -1, 0]}])";
  json.primitive_extra = R"(, "material": 0)";
  expect_error([&] { import_gltf(write("emit.gltf", json.text())); },
               {"emit.gltf", "materials[0].emissiveFactor", "negative"});

  json.materials = R"([{"emissiveFactor": [1, 1, 1],
      "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": -2}}}])";
  expect_error([&] { import_gltf(write("strength.gltf", json.text())); },
               {"strength.gltf", "KHR_materials_emissive_strength.emissiveStrength"});
}

TEST_F(ImportTest, GltfMaterialIndexOutOfRange) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.primitive_extra = R"(, "material": 3)";
  const fs::path file = write("mat.gltf", json.text());
  expect_error([&] { import_gltf(file); },
               {"mat.gltf: meshes[0].primitives[0].material: refers to materials[3]"});
}

TEST_F(ImportTest, GltfNodeCycle) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.nodes = R"([{"mesh": 0, "children": [1]}, {"children": [0]}])";
  const fs::path file = write("cycle.gltf", json.text());
  expect_error([&] { import_gltf(file); }, {"cycle.gltf", "nodes[0]", "reached twice"});
}

// ------------------------------------------------------------------------------------------------
// Hostile input (issue 15): each was a crash, a hang or a silently wrong import

TEST_F(ImportTest, ObjMtllibSymlinkLeavingTheFolderIsRefused) {
  // The lexical check let a symlink through to anywhere (/etc/passwd).
  write("outside.mtl", "newmtl m\nKd 0.5 0.5 0.5\n");
  fs::create_directories(dir_ / "sub");
  fs::create_symlink(dir_ / "outside.mtl", dir_ / "sub" / "link.mtl");
  const fs::path file = write("sub/link.obj", "mtllib link.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"link.obj", "mtllib link.mtl", "leaves the OBJ's folder"});
}

TEST_F(ImportTest, ObjAndMtlFifosAreRefusedWithoutHanging) {
  ASSERT_EQ(mkfifo((dir_ / "fifo.mtl").c_str(), 0600), 0);
  const fs::path file = write("fifo.obj", "mtllib fifo.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"mtllib fifo.mtl", "not a regular file"});
  ASSERT_EQ(mkfifo((dir_ / "pipe.obj").c_str(), 0600), 0);
  expect_error([&] { import_obj(dir_ / "pipe.obj"); }, {"pipe.obj", "not a regular file"});
  expect_error([&] { import_obj("/dev/zero"); }, {"/dev/zero", "not a regular file"});
}

TEST_F(ImportTest, ObjKeAboveTheRadianceLimitIsRefused) {
  write("hot.mtl", "newmtl m\nKd 0 0 0\nKe 1e20 0 0\n");
  const fs::path file = write("hot.obj", "mtllib hot.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n");
  expect_error([&] { import_obj(file); }, {"hot.mtl", "line 3", "Ke", "limit"});
}

TEST_F(ImportTest, GltfBufferSymlinkLeavingTheFolderIsRefused) {
  write("outside.bin", triangle_data());
  fs::create_directories(dir_ / "scene");
  fs::create_symlink(dir_ / "outside.bin", dir_ / "scene" / "tri.bin");
  const fs::path file = write("scene/link.gltf", GltfJson().text());
  expect_error([&] { import_gltf(file); },
               {"link.gltf: buffers[0].uri: path 'tri.bin' leaves the scene folder"});
}

TEST_F(ImportTest, GltfBufferFifoIsRefusedWithoutHanging) {
  ASSERT_EQ(mkfifo((dir_ / "tri.bin").c_str(), 0600), 0);
  const fs::path file = write("fifo.gltf", GltfJson().text());
  expect_error([&] { import_gltf(file); }, {"fifo.gltf: buffers[0].uri", "not a regular file"});
}

TEST_F(ImportTest, GltfGlbChunkLengthPastTheEndIsRefused) {
  GltfJson json;
  json.buffer = R"("byteLength": 44)";
  std::vector<unsigned char> bytes = glb(json.text(), triangle_data());
  // The BIN chunk's length field is the 8 bytes before its 44 bytes of data, at the end.
  const size_t at = bytes.size() - 44 - 8;
  const uint32_t too_long = 4000;
  std::memcpy(bytes.data() + at, &too_long, sizeof too_long);
  expect_error([&] { import_gltf(write("long.glb", bytes)); },
               {"long.glb: GLB chunk 1", "declares 4000 bytes"});
}

TEST_F(ImportTest, GltfDeepNestingIsRefusedBeforeTinygltfRecurses) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.nodes = R"([{"mesh": 0, "extras": )" + std::string(20000, '[') + std::string(20000, ']') + "}]";
  expect_error([&] { import_gltf(write("deep.gltf", json.text())); },
               {"deep.gltf", "nested deeper than 256"});
  std::string deep_glb = json.text();
  expect_error([&] { import_gltf(write("deep.glb", glb(deep_glb, triangle_data()))); },
               {"deep.glb", "nested deeper than 256"});
}

TEST_F(ImportTest, GltfIndicesOfTheWrongTypeAreRefusedNotDropped) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.nodes = R"([{"mesh": "zero"}])";
  expect_error([&] { import_gltf(write("zero.gltf", json.text())); },
               {"zero.gltf: nodes[0].mesh: \"zero\" is not an index"});
  json.nodes = R"([{"mesh": 0, "translation": "up"}])";
  expect_error([&] { import_gltf(write("up.gltf", json.text())); },
               {"up.gltf: nodes[0].translation", "array of numbers"});
}

TEST_F(ImportTest, GltfDuplicateKeysAreRefused) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.nodes = R"([{"mesh": 0, "mesh": 0}])";
  expect_error([&] { import_gltf(write("dup.gltf", json.text())); }, {"dup.gltf", "duplicate key 'mesh'"});
}

TEST_F(ImportTest, GltfLightIntensityThatOverflowsIsRefused) {
  write("tri.bin", triangle_data());
  GltfJson json;
  json.nodes = R"([{"mesh": 0, "extensions": {"KHR_lights_punctual": {"light": 0}}}])";
  std::string text = json.text();
  text.insert(text.rfind('}'), R"(, "extensionsUsed": ["KHR_lights_punctual"],
      "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 1e300}]}})");
  expect_error([&] { import_gltf(write("sun.gltf", text)); },
               {"sun.gltf", "lights[0].intensity", "limit"});

  json.materials = R"([{"emissiveFactor": [1, 1, 1],
      "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 1e300}}}])";
  json.primitive_extra = R"(, "material": 0)";
  json.nodes = R"([{"mesh": 0}])";
  expect_error([&] { import_gltf(write("bright.gltf", json.text())); },
               {"bright.gltf", "materials[0]", "radiance limit"});
}

}  // namespace
}  // namespace dl::detail
