// Reading libdirectlight JSON scenes (docs/scene_format.md, version 1) and dispatching to the OBJ and
// glTF importers. Every element is checked as it is read: unknown keys, wrong types, non-finite
// numbers and out-of-range values throw dl::Error("FILE: ELEMENT: PROBLEM").

#include <directlight/error.h>
#include <directlight/scene_loader.h>

#include "importers.h"
#include "input_checks.h"

#include <OpenImageIO/hash.h>
#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

namespace dl {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

std::string type_name(const json& j) {
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  if (j.is_array()) return "an array";
  if (j.is_object()) return "an object";
  return "null";
}

// Reads one JSON scene file; `fail` prefixes every message with the file's path.
class JsonSceneReader {
 public:
  explicit JsonSceneReader(fs::path file) : file_(std::move(file)), label_(detail::file_label(file_)) {}

  SceneDescription read(std::string_view text);

 private:
  [[noreturn]] void fail(const std::string& element, const std::string& what) const {
    throw Error(label_ + ": " + element + ": " + what);
  }
  void fail_if(const std::optional<detail::Problem>& problem) const {
    if (problem) fail(problem->element, problem->what);
  }

  void check_keys(const json& obj, const std::string& element,
                  std::initializer_list<std::string_view> allowed) const {
    if (!obj.is_object()) fail(element, "expected an object, got " + type_name(obj));
    for (const auto& [key, value] : obj.items()) {
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        std::string names;
        for (auto a : allowed) names += (names.empty() ? "" : ", ") + std::string(a);
        fail(element.empty() ? excerpt(key) : element + "." + excerpt(key),
             "unknown key (expected one of: " + names + ")");
      }
    }
  }

  const json& required(const json& obj, const std::string& element, const char* key) const {
    auto it = obj.find(key);
    if (it == obj.end()) fail(element.empty() ? key : element + "." + key, "missing");
    return *it;
  }

  float number(const json& j, const std::string& element) const {
    if (!j.is_number()) fail(element, "expected a number, got " + type_name(j));
    const double d = j.get<double>();
    if (!std::isfinite(d) || !std::isfinite(static_cast<float>(d)))
      fail(element, "not a finite number");
    return static_cast<float>(d);
  }

  int integer(const json& j, const std::string& element) const {
    if (!j.is_number_integer()) fail(element, "expected an integer, got " + type_name(j));
    if (j.is_number_unsigned() && j.get<std::uint64_t>() > static_cast<std::uint64_t>(INT32_MAX))
      fail(element, "integer out of range");
    const auto v = j.get<std::int64_t>();
    if (v < INT32_MIN || v > INT32_MAX) fail(element, "integer out of range");
    return static_cast<int>(v);
  }

  glm::vec3 vec3(const json& j, const std::string& element) const {
    if (!j.is_array() || j.size() != 3) fail(element, "expected an array of 3 numbers");
    return {number(j[0], element + "[0]"), number(j[1], element + "[1]"),
            number(j[2], element + "[2]")};
  }

  glm::vec3 nonnegative_vec3(const json& j, const std::string& element) const {
    glm::vec3 v = vec3(j, element);
    for (int c = 0; c < 3; ++c)
      if (v[c] < 0) fail(element, "must not be negative");
    return v;
  }

  // Radiance or irradiance: >= 0 and within the limit that keeps pixels finite.
  glm::vec3 radiance_vec3(const json& j, const std::string& element) const {
    const glm::vec3 v = nonnegative_vec3(j, element);
    if (std::string p = detail::radiance_problem(v); !p.empty()) fail(element, p);
    return v;
  }

  // The shape's world-space geometry must be traceable (Embree's coordinate bound).
  void check_placement(const TriangleMesh& mesh, const std::string& element) const {
    const glm::mat4 m = mesh.transform.matrix();
    std::vector<glm::vec3> world;
    world.reserve(mesh.positions.size());
    for (const glm::vec3& p : mesh.positions) world.emplace_back(m * glm::vec4(p, 1.0f));
    if (std::string p = detail::placement_problem(world); !p.empty()) fail(element, p);
  }

  glm::vec3 unit_interval_vec3(const json& j, const std::string& element) const {
    glm::vec3 v = nonnegative_vec3(j, element);
    for (int c = 0; c < 3; ++c)
      if (v[c] > 1) fail(element, "each channel must be in [0, 1]");
    return v;
  }

  Camera camera(const json& j) const;
  void materials(const json& j, SceneDescription& scene);
  void shape(const json& j, std::size_t index, SceneDescription& scene);
  Transform transform(const json& j, const std::string& element) const;
  Emission emission(const json& j, const std::string& element, Emission base) const;
  Sun sun(const json& j) const;
  Animation animation(const json& j, const SceneDescription& scene) const;
  fs::path resolve(const json& j, const std::string& element) const;

  fs::path file_;
  std::string label_;  // file_ for messages
  std::map<std::string, int, std::less<>> material_index_;
  std::map<std::string, std::size_t, std::less<>> shape_names_;  // name -> shapes[] index
  std::set<std::string, std::less<>> sphere_names_;
  std::optional<Camera> imported_camera_;  // the first camera of an imported glTF shape
};

Camera JsonSceneReader::camera(const json& j) const {
  check_keys(j, "camera", {"position", "look_at", "up", "fov_y", "resolution"});
  Camera c;
  c.position = vec3(required(j, "camera", "position"), "camera.position");
  c.look_at = vec3(required(j, "camera", "look_at"), "camera.look_at");
  if (j.contains("up")) c.up = vec3(j["up"], "camera.up");
  if (j.contains("fov_y")) c.fov_y = number(j["fov_y"], "camera.fov_y");
  if (j.contains("resolution")) {
    const json& r = j["resolution"];
    if (!r.is_array() || r.size() != 2) fail("camera.resolution", "expected [width, height]");
    for (int i = 0; i < 2; ++i) {
      const std::string e = "camera.resolution[" + std::to_string(i) + "]";
      c.resolution[i] = integer(r[i], e);
      if (c.resolution[i] < 1 || c.resolution[i] > 16384) fail(e, "must be in [1, 16384]");
    }
  }
  fail_if(detail::camera_problem(c));  // the same checks at_frame makes at every frame
  return c;
}

void JsonSceneReader::materials(const json& j, SceneDescription& scene) {
  if (!j.is_object()) fail("materials", "expected an object, got " + type_name(j));
  for (const auto& [name, m] : j.items()) {
    const std::string e = "materials." + excerpt(name);
    check_keys(m, e, {"albedo", "specular", "exponent"});
    Material mat;
    mat.name = name;
    mat.albedo = unit_interval_vec3(required(m, e, "albedo"), e + ".albedo");
    if (m.contains("specular") != m.contains("exponent"))
      fail(e, "specular and exponent must be given together");
    if (m.contains("specular")) {
      mat.specular = unit_interval_vec3(m["specular"], e + ".specular");
      mat.exponent = number(m["exponent"], e + ".exponent");
      if (mat.exponent < 0) fail(e + ".exponent", "must be >= 0");
      for (int c = 0; c < 3; ++c)
        if (mat.albedo[c] + mat.specular[c] > 1)
          fail(e, "albedo + specular exceeds 1 (the surface would create energy)");
    }
    material_index_[name] = static_cast<int>(scene.materials.size());
    scene.materials.push_back(mat);
  }
}

Transform JsonSceneReader::transform(const json& j, const std::string& element) const {
  check_keys(j, element, {"translate", "rotate", "scale"});
  Transform t;
  if (j.contains("translate")) t.translate = vec3(j["translate"], element + ".translate");
  if (j.contains("rotate")) {
    const json& r = j["rotate"];
    const std::string e = element + ".rotate";
    if (!r.is_array() || r.size() != 4) fail(e, "expected [axis_x, axis_y, axis_z, degrees]");
    glm::vec3 axis{number(r[0], e + "[0]"), number(r[1], e + "[1]"), number(r[2], e + "[2]")};
    if (glm::length(axis) == 0) fail(e, "the rotation axis is zero");
    t.rotate_axis = glm::normalize(axis);
    t.rotate_degrees = number(r[3], e + "[3]");
  }
  if (j.contains("scale")) {
    const json& s = j["scale"];
    const std::string e = element + ".scale";
    t.scale = s.is_array() ? vec3(s, e) : glm::vec3(number(s, e));
    if (t.scale.x == 0 || t.scale.y == 0 || t.scale.z == 0) fail(e, "must not be zero");
  }
  return t;
}

Emission JsonSceneReader::emission(const json& j, const std::string& element, Emission e) const {
  if (j.contains("emission")) e.radiance = radiance_vec3(j["emission"], element + ".emission");
  if (j.contains("emission_exponent")) {
    e.exponent = number(j["emission_exponent"], element + ".emission_exponent");
    if (e.exponent < 0) fail(element + ".emission_exponent", "must be >= 0");
  }
  if (j.contains("two_sided")) {
    if (!j["two_sided"].is_boolean())
      fail(element + ".two_sided", "expected a boolean, got " + type_name(j["two_sided"]));
    e.two_sided = j["two_sided"].get<bool>();
  }
  return e;
}

fs::path JsonSceneReader::resolve(const json& j, const std::string& element) const {
  if (!j.is_string()) fail(element, "expected a string, got " + type_name(j));
  std::error_code ec;
  const fs::path folder = fs::absolute(file_, ec).parent_path();
  fs::path full;
  const std::string problem =
      detail::locate_inside(folder, j.get<std::string>(), "the scene folder", &full);
  if (!problem.empty()) fail(element, problem);
  return full;
}

void JsonSceneReader::shape(const json& j, std::size_t index, SceneDescription& scene) {
  const std::string e = "shapes[" + std::to_string(index) + "]";
  if (!j.is_object()) fail(e, "expected an object, got " + type_name(j));
  const json& type_j = required(j, e, "type");
  if (!type_j.is_string()) fail(e + ".type", "expected a string, got " + type_name(type_j));
  const std::string type = type_j.get<std::string>();

  if (type == "triangles")
    check_keys(j, e, {"type", "name", "material", "emission", "two_sided", "emission_exponent",
                      "transform", "positions", "indices"});
  else if (type == "quad")
    check_keys(j, e, {"type", "name", "material", "emission", "two_sided", "emission_exponent",
                      "transform", "corner", "edge1", "edge2"});
  else if (type == "sphere")
    check_keys(j, e, {"type", "name", "material", "emission", "emission_exponent", "transform",
                      "center", "radius"});
  else if (type == "obj" || type == "gltf")
    check_keys(j, e, {"type", "name", "material", "emission", "two_sided", "emission_exponent",
                      "transform", "file"});
  else
    fail(e + ".type", "unknown shape type '" + excerpt(type) + "' (expected triangles, quad, sphere, obj, gltf)");

  std::string name;
  if (j.contains("name")) {
    if (!j["name"].is_string()) fail(e + ".name", "expected a string, got " + type_name(j["name"]));
    name = j["name"].get<std::string>();
    if (name.empty()) fail(e + ".name", "is empty");
    if (auto it = shape_names_.find(name); it != shape_names_.end())
      fail(e + ".name", "duplicate shape name '" + excerpt(name) + "' (also shapes[" +
                            std::to_string(it->second) + "])");
    shape_names_[name] = index;
  }
  int material = -1;
  if (j.contains("material")) {
    const json& m = j["material"];
    if (!m.is_string()) fail(e + ".material", "expected a string, got " + type_name(m));
    auto it = material_index_.find(m.get<std::string>());
    if (it == material_index_.end())
      fail(e + ".material", "unknown material '" + excerpt(m.get<std::string>()) + "'");
    material = it->second;
  }
  const Transform xf = j.contains("transform") ? transform(j["transform"], e + ".transform")
                                               : Transform{};
  const Emission em = emission(j, e, Emission{});

  if (type == "sphere") {
    Sphere s;
    s.name = name;
    s.center = vec3(required(j, e, "center"), e + ".center");
    s.radius = number(required(j, e, "radius"), e + ".radius");
    if (!(s.radius > 0)) fail(e + ".radius", "must be > 0");
    if (xf.scale.x != xf.scale.y || xf.scale.x != xf.scale.z)
      fail(e + ".transform.scale", "a sphere's scale must be uniform");
    s.material = material;
    s.emission = em;
    s.transform = xf;
    const float radius = s.radius * std::abs(xf.scale.x);
    if (std::string p = detail::placement_problem(glm::vec3(xf.matrix() * glm::vec4(s.center, 1.0f)), radius);
        !p.empty())
      fail(e, p);
    if (!name.empty()) sphere_names_.insert(name);
    scene.spheres.push_back(s);
    return;
  }

  if (type == "obj" || type == "gltf") {
    const fs::path file = resolve(required(j, e, "file"), e + ".file");
    detail::ImportedScene imported =
        type == "obj" ? detail::import_obj(file) : detail::import_gltf(file);
    const int offset = static_cast<int>(scene.materials.size());
    for (Material& m : imported.materials) {
      m.name = file.filename().string() + ":" + m.name;
      scene.materials.push_back(m);
    }
    for (TriangleMesh& mesh : imported.meshes) {
      mesh.name = name;
      if (material >= 0) mesh.material = material;
      else if (mesh.material >= 0) mesh.material += offset;
      // The shape's own keys override what the file says.
      if (j.contains("emission")) mesh.emission.radiance = em.radiance;
      if (j.contains("emission_exponent")) mesh.emission.exponent = em.exponent;
      if (j.contains("two_sided")) mesh.emission.two_sided = em.two_sided;
      mesh.transform = xf;
      if (!mesh.node_animation) check_placement(mesh, e);  // animated ones: at each frame
      scene.meshes.push_back(std::move(mesh));  // with its node_animation, if any
    }
    scene.gltf_animation_seconds =
        std::max(scene.gltf_animation_seconds, imported.animation_seconds);
    if (!scene.sun && imported.sun) scene.sun = imported.sun;
    if (!imported_camera_ && imported.camera) imported_camera_ = imported.camera;
    for (auto& w : imported.warnings) scene.warnings.push_back(std::move(w));
    return;
  }

  TriangleMesh mesh;
  mesh.name = name;
  mesh.material = material;
  mesh.emission = em;
  mesh.transform = xf;
  if (type == "quad") {
    const glm::vec3 c = vec3(required(j, e, "corner"), e + ".corner");
    const glm::vec3 e1 = vec3(required(j, e, "edge1"), e + ".edge1");
    const glm::vec3 e2 = vec3(required(j, e, "edge2"), e + ".edge2");
    // Front = edge1 x edge2 = (v1 - v0) x (v2 - v0) for both triangles.
    mesh.positions = {c, c + e1, c + e1 + e2, c + e2};
    mesh.indices = {{0, 1, 2}, {0, 2, 3}};
  } else {
    const json& pos = required(j, e, "positions");
    if (!pos.is_array() || pos.empty()) fail(e + ".positions", "expected a non-empty array");
    for (std::size_t i = 0; i < pos.size(); ++i)
      mesh.positions.push_back(vec3(pos[i], e + ".positions[" + std::to_string(i) + "]"));
    const json& idx = required(j, e, "indices");
    if (!idx.is_array() || idx.empty()) fail(e + ".indices", "expected a non-empty array");
    for (std::size_t t = 0; t < idx.size(); ++t) {
      const std::string te = e + ".indices[" + std::to_string(t) + "]";
      if (!idx[t].is_array() || idx[t].size() != 3) fail(te, "expected an array of 3 indices");
      glm::uvec3 tri;
      for (int k = 0; k < 3; ++k) {
        const std::string ke = te + "[" + std::to_string(k) + "]";
        const int v = integer(idx[t][k], ke);
        if (v < 0 || static_cast<std::size_t>(v) >= mesh.positions.size())
          fail(ke, "index " + std::to_string(v) + " out of range (" +
                       std::to_string(mesh.positions.size()) + " positions)");
        tri[k] = static_cast<unsigned>(v);
      }
      mesh.indices.push_back(tri);
    }
  }
  check_placement(mesh, e);
  scene.meshes.push_back(std::move(mesh));
}

Sun JsonSceneReader::sun(const json& j) const {
  check_keys(j, "sun", {"direction", "irradiance", "angular_diameter"});
  Sun s;
  const glm::vec3 d = vec3(required(j, "sun", "direction"), "sun.direction");
  if (glm::length(d) == 0) fail("sun.direction", "is zero");
  s.direction = glm::normalize(d);
  s.irradiance = nonnegative_vec3(required(j, "sun", "irradiance"), "sun.irradiance");
  if (j.contains("angular_diameter")) {
    s.angular_diameter = number(j["angular_diameter"], "sun.angular_diameter");
    if (!(s.angular_diameter >= 0 && s.angular_diameter < 180))
      fail("sun.angular_diameter", "must be in [0, 180) degrees");
  }
  fail_if(detail::sun_problem(s));  // a disc too small for float, a radiance that overflows
  return s;
}

Animation JsonSceneReader::animation(const json& j, const SceneDescription& scene) const {
  check_keys(j, "animation", {"frames", "tracks"});
  Animation a;
  const json& frames = required(j, "animation", "frames");
  if (!frames.is_array() || frames.size() != 2) fail("animation.frames", "expected [first, last]");
  a.first_frame = integer(frames[0], "animation.frames[0]");
  a.last_frame = integer(frames[1], "animation.frames[1]");
  if (a.last_frame < a.first_frame) fail("animation.frames", "last frame is before the first");
  if (!j.contains("tracks")) return a;
  const json& tracks = j["tracks"];
  if (!tracks.is_array()) fail("animation.tracks", "expected an array, got " + type_name(tracks));
  for (std::size_t t = 0; t < tracks.size(); ++t) {
    const std::string e = "animation.tracks[" + std::to_string(t) + "]";
    check_keys(tracks[t], e, {"target", "keys"});
    const json& target_j = required(tracks[t], e, "target");
    if (!target_j.is_string()) fail(e + ".target", "expected a string, got " + type_name(target_j));
    const std::string target = target_j.get<std::string>();
    Track track;
    bool scalar = false;
    bool nonnegative = false;
    using T = Track::Target;
    static const std::map<std::string, T, std::less<>> fixed = {
        {"camera.position", T::CameraPosition}, {"camera.look_at", T::CameraLookAt},
        {"camera.up", T::CameraUp},             {"camera.fov_y", T::CameraFovY},
        {"sun.direction", T::SunDirection},     {"sun.irradiance", T::SunIrradiance}};
    if (auto it = fixed.find(target); it != fixed.end()) {
      track.target = it->second;
      scalar = track.target == T::CameraFovY;
      nonnegative = track.target == T::SunIrradiance;
      if ((track.target == T::SunDirection || track.target == T::SunIrradiance) && !scene.sun)
        fail(e + ".target", "unknown animation target '" + excerpt(target) + "' (the scene has no sun)");
    } else {
      const auto dot = target.rfind('.');
      const std::string shape = dot == std::string::npos ? "" : target.substr(0, dot);
      const std::string prop = dot == std::string::npos ? "" : target.substr(dot + 1);
      if (shape.empty() || !shape_names_.contains(shape))
        fail(e + ".target", "unknown animation target '" + excerpt(target) + "' (no shape named '" +
                                excerpt(shape) + "')");
      track.shape = shape;
      if (prop == "translate") {
        track.target = T::ShapeTranslate;
      } else if (prop == "emission") {
        track.target = T::ShapeEmission;
        nonnegative = true;
      } else if (prop == "center" && sphere_names_.contains(shape)) {
        track.target = T::SphereCenter;
      } else {
        fail(e + ".target", "unknown animation target '" + excerpt(target) +
                                "' (expected NAME.translate, NAME.emission or, for spheres, NAME.center)");
      }
    }
    const json& keys = required(tracks[t], e, "keys");
    if (!keys.is_array() || keys.empty()) fail(e + ".keys", "expected a non-empty array");
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const std::string ke = e + ".keys[" + std::to_string(k) + "]";
      if (!keys[k].is_array() || keys[k].size() != 2) fail(ke, "expected [frame, value]");
      const double frame = number(keys[k][0], ke + "[0]");
      if (!track.frames.empty() && frame <= track.frames.back())
        fail(ke + "[0]", "frames must increase");
      glm::vec3 v = scalar ? glm::vec3(number(keys[k][1], ke + "[1]"))
                           : (nonnegative ? nonnegative_vec3(keys[k][1], ke + "[1]")
                                          : vec3(keys[k][1], ke + "[1]"));
      if (scalar && !(v.x > 0 && v.x < 180)) fail(ke + "[1]", "fov_y must be in (0, 180) degrees");
      if (track.target == T::SunDirection && glm::length(v) == 0) fail(ke + "[1]", "is zero");
      if (track.target == T::ShapeEmission) {
        if (std::string p = detail::radiance_problem(v); !p.empty()) fail(ke + "[1]", p);
      }
      if (track.target == T::SunIrradiance) {  // with the scene's sun disc
        Sun keyed = *scene.sun;
        keyed.irradiance = v;
        if (const auto p = detail::sun_problem(keyed)) fail(ke + "[1]", p->what);
      }
      track.frames.push_back(frame);
      track.values.push_back(v);
    }
    a.tracks.push_back(std::move(track));
  }
  return a;
}

SceneDescription JsonSceneReader::read(std::string_view text) {
  const json root = detail::parse_json(text, label_);
  if (!root.is_object()) fail("(top level)", "expected an object, got " + type_name(root));
  check_keys(root, "", {"directlight", "camera", "materials", "shapes", "sun", "animation"});
  const json& version = required(root, "", "directlight");
  if (!version.is_number_integer() || version.get<std::int64_t>() != 1)
    fail("directlight", "unsupported format version (expected 1)");

  SceneDescription scene;
  scene.source = file_.string();
  if (root.contains("materials")) materials(root["materials"], scene);
  if (root.contains("sun")) scene.sun = sun(root["sun"]);
  if (root.contains("shapes")) {
    const json& shapes = root["shapes"];
    if (!shapes.is_array()) fail("shapes", "expected an array, got " + type_name(shapes));
    for (std::size_t i = 0; i < shapes.size(); ++i) shape(shapes[i], i, scene);
  }
  if (root.contains("camera")) scene.camera = camera(root["camera"]);
  else if (imported_camera_) scene.camera = *imported_camera_;  // docs/scene_format.md, glTF
  else fail("camera", "missing");
  if (root.contains("animation")) scene.animation = animation(root["animation"], scene);
  return scene;
}

// A scene that is a single imported file: its own camera and sun, or the format's defaults.
SceneDescription read_imported(const fs::path& file, bool gltf) {
  detail::ImportedScene imported = gltf ? detail::import_gltf(file) : detail::import_obj(file);
  SceneDescription scene;
  scene.source = file.string();
  scene.materials = std::move(imported.materials);
  scene.meshes = std::move(imported.meshes);
  scene.sun = imported.sun;
  scene.gltf_animation_seconds = imported.animation_seconds;
  scene.warnings = std::move(imported.warnings);
  if (imported.camera) scene.camera = *imported.camera;
  else scene.warnings.push_back(file.string() + ": no camera; using the default camera");
  return scene;
}

// Zero-area emissive triangles carry no power and would break area sampling: drop them.
void drop_degenerate_emitters(SceneDescription& scene) {
  std::size_t dropped = 0;
  for (TriangleMesh& mesh : scene.meshes) {
    if (!mesh.emission.is_emissive()) continue;
    std::erase_if(mesh.indices, [&](const glm::uvec3& t) {
      const glm::vec3 a = mesh.positions[t[1]] - mesh.positions[t[0]];
      const glm::vec3 b = mesh.positions[t[2]] - mesh.positions[t[0]];
      const bool degenerate =
          glm::length(glm::cross(a, b)) <= 1e-7f * (glm::dot(a, a) + glm::dot(b, b));
      dropped += degenerate;
      return degenerate;
    });
  }
  if (dropped > 0)
    scene.warnings.push_back(scene.source + ": dropped " + std::to_string(dropped) +
                             " degenerate (zero-area) emissive triangle" + (dropped > 1 ? "s" : ""));
}

}  // namespace

SceneDescription load_scene(const fs::path& file) {
  const std::string label = detail::file_label(file);
  // Refused before anything opens it: a missing file, a folder, a FIFO or device, a loop.
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0) {
    if (errno == ENOENT) throw Error(label + ": no such file");
    throw Error(label + ": cannot open file (" + std::strerror(errno) + ")");
  }
  if (S_ISDIR(st.st_mode)) throw Error(label + ": is a directory, not a scene file");
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool json_scene = ext == ".json";
  if (!json_scene && ext != ".obj" && ext != ".gltf" && ext != ".glb")
    throw Error(label + ": unknown scene file extension '" + excerpt(ext) +
                "' (expected .json, .obj, .gltf or .glb)");
  try {
    std::string bytes, problem;
    if (!detail::read_regular_file(file, json_scene ? detail::kMaxSceneFileBytes : detail::kMaxMeshFileBytes,
                                   &bytes, &problem))
      throw Error(label + ": " + problem);
    // A fingerprint of the file as it was read, so a render can name the exact scene it came from.
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx",
                  static_cast<unsigned long long>(OIIO::farmhash::Fingerprint64(bytes.data(), bytes.size())));
    SceneDescription scene;
    if (json_scene) {
      scene = JsonSceneReader(file).read(bytes);
    } else {
      bytes = std::string();  // the importer reads the file itself
      scene = read_imported(file, ext != ".obj");
    }
    drop_degenerate_emitters(scene);
    scene.source_hash = hex;
    return scene;
  } catch (const fs::filesystem_error& e) {  // whatever path handling missed: one clear error
    throw Error(label + ": " + excerpt(e.code().message(), 200));
  } catch (const std::bad_alloc&) {
    throw Error(label + ": not enough memory to load the scene");
  }
}

}  // namespace dl
