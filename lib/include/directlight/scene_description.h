#pragma once
// A scene as plain data, independent of the file it came from (JSON, OBJ, glTF): what the loaders
// produce, what animation evaluates, and what Scene and LightSet are built from. Units follow
// docs/scene_format.md: linear Rec.709 RGB, radiance in W sr^-1 m^-2, irradiance in W m^-2, degrees.

#include <directlight/export.h>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace dl {

// Scale, then rotate (about `rotate_axis` by `rotate_degrees`), then translate.
struct DL_API Transform {
  glm::vec3 translate{0.0f};
  glm::vec3 rotate_axis{0.0f, 1.0f, 0.0f};
  float rotate_degrees = 0.0f;
  glm::vec3 scale{1.0f};

  glm::mat4 matrix() const;
  bool is_identity() const;
};

// Where an imported glTF node is at a time: its world matrix as a function of glTF time (seconds),
// for a node that is animated or has an animated ancestor. The matrix is the product down the
// chain of nodes from the root: parent_0 * TRS_0(t) * parent_1 * TRS_1(t) * ... * below, where
// TRS_k is an animated node (translate * rotate * scale, each from its sampler if it has one, else
// from the node's static pose) and parent_k and below combine the static nodes between them. The
// importer shares one (read-only) NodeAnimation among everything that hangs from the same node.
struct DL_API NodeAnimation {
  // One glTF animation sampler. `times` are the keys in seconds (at least one, >= 0, strictly
  // increasing); `values` are xyz (translation, scale) or a unit quaternion in glTF's x, y, z, w
  // order (rotation), one per key, or three per key for CubicSpline (in-tangent, value,
  // out-tangent, as glTF stores them). Linear interpolates rotations by shortest-path slerp,
  // Step holds each key until the next, CubicSpline is glTF's cubic Hermite spline (rotations
  // renormalized). Before the first key and after the last, the end values hold.
  struct Sampler {
    enum class Interpolation { Linear, Step, CubicSpline };
    Interpolation interpolation = Interpolation::Linear;
    std::vector<float> times;
    std::vector<glm::vec4> values;
  };
  struct Node {
    glm::mat4 parent{1.0f};          // the static nodes above this one (below the previous
                                     // animated node, or from the root), combined
    glm::vec3 translation{0.0f};     // the node's static pose, used where it has no sampler
    glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
    glm::vec3 scale{1.0f};
    std::shared_ptr<const Sampler> translation_sampler;  // null: the static value
    std::shared_ptr<const Sampler> rotation_sampler;
    std::shared_ptr<const Sampler> scale_sampler;
  };
  std::string source;                // "FILE: nodes[i]", the node itself, for messages
  std::vector<Node> chain;           // the animated nodes, from the root down
  glm::mat4 below{1.0f};             // the static nodes below the last animated one, down to and
                                     // including the node itself, combined

  // Defined in animation.cpp. A sampler without keys, or with fewer values than its keys need,
  // counts as absent.
  glm::mat4 world_matrix(double seconds) const;
};

struct DL_API Camera {
  glm::vec3 position{0.0f, 1.0f, 3.5f};
  glm::vec3 look_at{0.0f, 1.0f, 0.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float fov_y = 40.0f;                   // full vertical field of view, degrees, in (0, 180)
  glm::ivec2 resolution{512, 512};       // width, height, each in [1, 16384]
  // A glTF camera on an animated node: at_frame sets position, look_at and up from the node's
  // matrix (looking down its -Z, +Y up); fov_y and resolution stay. Null: a fixed camera.
  std::shared_ptr<const NodeAnimation> node_animation{};
};

// Lambertian reflectance plus an optional normalized Phong lobe (specular == 0: none).
struct DL_API Material {
  std::string name;
  glm::vec3 albedo{0.5f};
  glm::vec3 specular{0.0f};
  float exponent = 0.0f;
};

// The emission of a luminaire shape: Le(theta') = emission * cos^m(theta'), theta' from the normal.
struct DL_API Emission {
  glm::vec3 radiance{0.0f};              // W sr^-1 m^-2 per channel, >= 0
  float exponent = 0.0f;                 // m >= 0; 0 is diffuse
  bool two_sided = false;                // emits from the back too (meshes; spheres emit outward)

  bool is_emissive() const { return radiance.x > 0 || radiance.y > 0 || radiance.z > 0; }
};

// Triangles in the shape's own space; `transform` places them in the world. The front of a
// triangle is the side of (v1 - v0) x (v2 - v0). The positions of a mesh of an animated glTF node
// are in that node's own space (`node_animation` set): at_frame multiplies them by the node's
// matrix at the frame's time (and swaps two corners of each triangle where that matrix mirrors),
// then `transform` applies on top as for any mesh.
struct DL_API TriangleMesh {
  std::string name;                      // the scene shape's name ("" if none); shared by the
                                         // meshes an imported file expands into
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> indices;
  int material = -1;                     // index into SceneDescription::materials, -1: default grey
  Emission emission;
  Transform transform;
  std::shared_ptr<const NodeAnimation> node_animation{};  // null: `positions` are the shape's own
};

struct DL_API Sphere {
  std::string name;
  glm::vec3 center{0.0f};
  float radius = 1.0f;                   // > 0
  int material = -1;
  Emission emission;
  Transform transform;                   // scale must be uniform
};

// A distant luminaire: irradiance on a surface facing it, spread uniformly over a cone.
struct DL_API Sun {
  glm::vec3 direction{0.0f, 1.0f, 0.0f}; // unit, from the scene towards the sun
  glm::vec3 irradiance{0.0f};            // W m^-2 per channel
  float angular_diameter = 0.53f;        // degrees; 0 is a delta direction
  // A glTF directional light on an animated node: at_frame sets direction to the node's +Z (the
  // light shines down -Z). Null: a fixed direction.
  std::shared_ptr<const NodeAnimation> node_animation{};
};

// One animated property; keys are (frame, value) in increasing frame order, interpolated linearly
// and held constant outside the keys. Scalar targets (camera.fov_y) use value.x.
struct DL_API Track {
  enum class Target {
    CameraPosition, CameraLookAt, CameraUp, CameraFovY, SunDirection, SunIrradiance,
    ShapeTranslate, ShapeEmission, SphereCenter
  };
  Target target = Target::CameraPosition;
  std::string shape;                     // the shape's name for Shape* and SphereCenter targets
  std::vector<double> frames;
  std::vector<glm::vec3> values;
};

struct DL_API Animation {
  int first_frame = 1;
  int last_frame = 1;
  std::vector<Track> tracks;
};

struct DL_API SceneDescription {
  std::string source;                    // the file it was loaded from, for messages
  std::string source_hash;               // 16 hex digits: farmhash Fingerprint64 of its bytes
  Camera camera;
  std::vector<Material> materials;
  std::vector<TriangleMesh> meshes;
  std::vector<Sphere> spheres;
  std::optional<Sun> sun;
  std::optional<Animation> animation;
  // The end (last key time, seconds) of the longest glTF animation played by an imported file;
  // 0 if none. Without an `animation` block this is what gives the scene its frame range
  // (dl::frame_range).
  double gltf_animation_seconds = 0.0;
  std::vector<std::string> warnings;     // non-fatal findings of the loader, one line each
};

}  // namespace dl
