// glTF 2.0 import through tinygltf 2.7 (Debian's shared library holds the implementation, built
// with its stb_image and filesystem defaults, so no TINYGLTF_* macro is defined here).
//
// What tinygltf 2.7 checks by itself: JSON syntax, required properties, the GLB header and chunk
// lengths, a GLB BIN chunk or external .bin shorter than (for .bin: different from) the buffer's
// byteLength, base64 data URIs, byteStride <= 252 and a multiple of 4, and that a primitive's
// indices accessor exists and has a bufferView. What it does not check, and this file does:
// bufferView and accessor ranges, every other index (nodes, meshes, materials, cameras, lights,
// accessors of attributes, the scene), node cycles, index values against the vertex count,
// component types, non-finite numbers, and buffer or image paths that leave the file's folder
// (tinygltf also looks for them in the working directory, which the file callbacks below refuse).
//
// Animations: the samplers of translation, rotation and scale channels are read into
// NodeAnimation samplers and checked (accessor types, counts, finite values, key times >= 0 and
// strictly increasing, unit rotation quaternions). Nodes that are animated or have an animated
// ancestor are not baked: their meshes keep the node's own space and carry the chain of nodes
// from the root (dl::at_frame evaluates it); all other nodes are baked as before.

#include "importers.h"
#include "input_checks.h"

#include <directlight/error.h>

#include <tiny_gltf.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string_view>
#include <tuple>
#include <utility>

namespace dl::detail {
namespace {

namespace fs = std::filesystem;

constexpr float kPi = 3.14159265358979323846f;

[[noreturn]] void fail(const std::string& file, const std::string& element,
                       const std::string& problem) {
  throw Error(file + ": " + element + ": " + problem);
}

std::string idx(const char* array, size_t i) {
  return std::string(array) + "[" + std::to_string(i) + "]";
}

// Returns false (and says why in `problem`) instead of throwing: tinygltf calls it back too.
bool read_bytes(const fs::path& file, std::vector<unsigned char>* bytes, std::string* problem) {
  return read_regular_file(file, kMaxMeshFileBytes, bytes, problem);
}

// URIs are percent-encoded; this decodes them exactly as tinygltf 2.7 does before it opens the
// file (its dlib::urldecode), so that the folder check sees the path tinygltf would open.
std::string percent_decode(const std::string& uri) {
  const auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return 0;
  };
  std::string out;
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '+') {
      out.push_back(' ');
    } else if (uri[i] == '%' && uri.size() > i + 2) {
      out.push_back(static_cast<char>(hex(uri[i + 1]) << 4 | hex(uri[i + 2])));
      i += 2;
    } else {
      out.push_back(uri[i]);
    }
  }
  return out;
}

bool is_data_uri(const std::string& uri) {
  return uri.rfind("data:", 0) == 0;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) lines.push_back(line);
    start = end + 1;
  }
  return lines;
}

std::string one_line(const std::string& text) {
  std::string out;
  for (const std::string& line : lines_of(text)) {
    if (!out.empty()) out += "; ";
    out += line;
  }
  return out;
}

// --- File access for tinygltf: only below the glTF's own folder ---

struct FolderFs {
  std::string folder;  // absolute; tinygltf joins it and the uri with '/'
};

// The uri part of a path tinygltf built as folder + "/" + uri; nothing for its second try,
// "./" + uri in the working directory.
std::optional<std::string> uri_in_folder(const std::string& path, const FolderFs& state) {
  const std::string prefix = state.folder.back() == '/' ? state.folder : state.folder + "/";
  if (path.compare(0, prefix.size(), prefix) != 0) return std::nullopt;
  return path.substr(prefix.size());
}

bool fs_file_exists(const std::string& path, void* user) {
  auto& state = *static_cast<FolderFs*>(user);
  const std::optional<std::string> uri = uri_in_folder(path, state);
  fs::path located;
  return uri && locate_inside(state.folder, *uri, "the scene folder", &located).empty();
}

std::string fs_expand(const std::string& path, void*) {
  return path;
}

bool fs_read(std::vector<unsigned char>* out, std::string* err, const std::string& path,
             void* user) {
  auto& state = *static_cast<FolderFs*>(user);
  const std::optional<std::string> uri = uri_in_folder(path, state);
  fs::path located;
  std::string problem = uri ? locate_inside(state.folder, *uri, "the scene folder", &located)
                            : "path leaves the scene folder";
  if (!problem.empty()) {
    if (err) *err += problem;
    return false;
  }
  if (!read_bytes(located, out, &problem)) {
    if (err) *err += problem;
    return false;
  }
  return true;
}

// Textures are not read in format version 1: skip decoding images altogether.
bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                const unsigned char*, int, void*) {
  return true;
}

// tinygltf stops at the first buffer that fails, so model.buffers.size() is that buffer's index.
// These are the messages of its ParseBuffer and LoadExternalFile (tinygltf 2.7).
bool is_buffer_error(const std::string& err) {
  for (const char* marker :
       {"File not found", "File size mismatch", "File read error", "File is empty",
        "Invalid `byteLength'", "in Buffer", "`Buffer'", "non binary glTF file buffer"}) {
    if (err.find(marker) != std::string::npos) return true;
  }
  return false;
}

// --- Accessor layout ---

size_t component_size(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;  // INT and DOUBLE are not glTF 2.0 accessor types
  }
}

// Element size in bytes; matrix columns of 1- and 2-byte components are padded to 4 bytes.
size_t element_size(int type, size_t component) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return component;
    case TINYGLTF_TYPE_VEC2:
      return 2 * component;
    case TINYGLTF_TYPE_VEC3:
      return 3 * component;
    case TINYGLTF_TYPE_VEC4:
      return 4 * component;
    case TINYGLTF_TYPE_MAT2:
      return 2 * ((2 * component + 3) / 4 * 4);
    case TINYGLTF_TYPE_MAT3:
      return 3 * ((3 * component + 3) / 4 * 4);
    case TINYGLTF_TYPE_MAT4:
      return 4 * 4 * component;
    default:
      return 0;
  }
}

bool finite(const std::vector<double>& values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

bool finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Numbers in messages as the file would write them (6 significant digits, not to_string's "%f").
std::string num(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

std::string join(const std::vector<double>& values) {
  std::string out;
  for (double v : values) {
    if (!out.empty()) out += ' ';
    out += num(v);
  }
  return out;
}

// A node's static pose.
struct Trs {
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 scale{1.0f};
};

// One component of an accessor element as a float: float as it is, normalized integers mapped to
// [0, 1] or [-1, 1] as glTF 2.0 specifies.
float component_value(int type, const unsigned char* data) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v = 0;
      std::memcpy(&v, data, sizeof v);
      return std::max(static_cast<float>(v) / 127.0f, -1.0f);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return static_cast<float>(data[0]) / 255.0f;
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v = 0;
      std::memcpy(&v, data, sizeof v);
      return std::max(static_cast<float>(v) / 32767.0f, -1.0f);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v = 0;
      std::memcpy(&v, data, sizeof v);
      return static_cast<float>(v) / 65535.0f;
    }
    default: {
      float v = 0.0f;
      std::memcpy(&v, data, sizeof v);
      return v;
    }
  }
}

enum class Path { kTranslation, kRotation, kScale };

const char* path_name(Path path) {
  switch (path) {
    case Path::kTranslation:
      return "translation";
    case Path::kRotation:
      return "rotation";
    case Path::kScale:
      return "scale";
  }
  return "";
}

using SamplerPtr = std::shared_ptr<const NodeAnimation::Sampler>;
using NodeAnimationPtr = std::shared_ptr<const NodeAnimation>;

// The samplers that animate one node (null: that property is static).
struct NodeSamplers {
  SamplerPtr translation;
  SamplerPtr rotation;
  SamplerPtr scale;

  bool any() const { return translation || rotation || scale; }
};

// A primitive's triangles in its mesh's own space, decoded once per primitive however many nodes
// instance it.
struct Geometry {
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> indices;
};

class GltfReader {
 public:
  GltfReader(const tinygltf::Model& model, std::string file, fs::path folder)
      : model_(model), file_(std::move(file)), folder_(std::move(folder)) {}

  ImportedScene read();

 private:
  void check_extensions() const;
  void check_buffer_views() const;
  void check_accessors() const;
  void check_images() const;
  void read_materials();
  void read_animations();
  SamplerPtr read_sampler(size_t animation, size_t sampler, Path path);
  std::pair<std::vector<int>, std::string> root_nodes() const;
  Trs static_trs(size_t node) const;
  glm::mat4 local_matrix(size_t node) const;
  NodeAnimationPtr node_animation(size_t node, const glm::mat4& parent, const glm::mat4& local,
                                  const NodeAnimationPtr& above) const;
  void visit(size_t node, const glm::mat4& world, const NodeAnimationPtr& animation);
  void add_primitive(size_t node, size_t mesh, size_t prim, const glm::mat4& world,
                     const NodeAnimationPtr& animation);
  const Geometry& geometry(size_t mesh, size_t prim);
  void read_camera(size_t node, const glm::mat4& world, const NodeAnimationPtr& animation);
  void read_light(size_t node, const glm::mat4& world, const NodeAnimationPtr& animation);
  size_t checked_index(int index, size_t size, const std::string& element, const char* array) const;
  const unsigned char* element_data(const tinygltf::Accessor& accessor, size_t i) const;

  const tinygltf::Model& model_;
  std::string file_;
  fs::path folder_;  // the file's own, which its URIs may not leave
  ImportedScene scene_;
  std::vector<Emission> material_emission_;
  std::map<std::pair<size_t, size_t>, Geometry> geometry_;
  std::set<std::pair<size_t, size_t>> skipped_primitives_;       // mode other than TRIANGLES
  std::set<std::pair<size_t, size_t>> unpositioned_primitives_;  // no POSITION attribute
  std::vector<NodeSamplers> node_samplers_;                       // per node
  std::map<std::tuple<size_t, size_t, Path>, SamplerPtr> samplers_;  // (animation, sampler, path)
  size_t weight_channels_ = 0;
  size_t other_channels_ = 0;
  size_t untargeted_channels_ = 0;
  size_t skinned_instances_ = 0;
  size_t morphed_instances_ = 0;
  size_t other_lights_ = 0;
  size_t extra_suns_ = 0;
};

size_t GltfReader::checked_index(int index, size_t size, const std::string& element,
                                 const char* array) const {
  if (index < 0) fail(file_, element, std::to_string(index) + " is not an index into " + array);
  if (static_cast<size_t>(index) >= size) {
    fail(file_, element,
         "refers to " + idx(array, static_cast<size_t>(index)) + ", which does not exist");
  }
  return static_cast<size_t>(index);
}

// Geometry-changing extensions this importer does not implement must not be silently ignored.
void GltfReader::check_extensions() const {
  for (size_t i = 0; i < model_.extensionsRequired.size(); ++i) {
    const std::string& name = model_.extensionsRequired[i];
    const bool supported = name == "KHR_lights_punctual" || name.rfind("KHR_materials_", 0) == 0 ||
                           name.rfind("KHR_texture_", 0) == 0 || name.rfind("EXT_texture_", 0) == 0;
    if (!supported) fail(file_, idx("extensionsRequired", i), excerpt(name) + " is not supported");
  }
}

void GltfReader::check_buffer_views() const {
  for (size_t i = 0; i < model_.bufferViews.size(); ++i) {
    const tinygltf::BufferView& view = model_.bufferViews[i];
    const std::string element = idx("bufferViews", i);
    const size_t b =
        checked_index(view.buffer, model_.buffers.size(), element + ".buffer", "buffers");
    const size_t size = model_.buffers[b].data.size();
    if (view.byteOffset > size || view.byteLength > size - view.byteOffset) {
      fail(file_, element,
           "extends past the end of " + idx("buffers", b) + " (byteOffset " +
               std::to_string(view.byteOffset) + " + byteLength " +
               std::to_string(view.byteLength) + " > " + std::to_string(size) + " bytes)");
    }
  }
}

void GltfReader::check_accessors() const {
  for (size_t i = 0; i < model_.accessors.size(); ++i) {
    const tinygltf::Accessor& accessor = model_.accessors[i];
    const std::string element = idx("accessors", i);
    const size_t component = component_size(accessor.componentType);
    if (component == 0) {
      fail(file_, element + ".componentType",
           std::to_string(accessor.componentType) + " is not a glTF 2.0 component type");
    }
    const size_t size = element_size(accessor.type, component);
    if (size == 0) fail(file_, element + ".type", "unknown accessor type");
    if (accessor.bufferView < 0) continue;  // all zeros (or sparse only), nothing to range-check
    const size_t v = checked_index(accessor.bufferView, model_.bufferViews.size(),
                                   element + ".bufferView", "bufferViews");
    const tinygltf::BufferView& view = model_.bufferViews[v];
    const size_t stride = view.byteStride != 0 ? view.byteStride : size;
    if (stride < size) {
      fail(file_, element,
           "elements of " + std::to_string(size) + " bytes do not fit the byteStride " +
               std::to_string(stride) + " of " + idx("bufferViews", v));
    }
    if (accessor.count == 0) continue;
    // offset + stride * (count - 1) + size <= length, without overflow.
    const size_t length = view.byteLength;
    if (accessor.byteOffset > length || size > length - accessor.byteOffset ||
        (accessor.count - 1) > (length - accessor.byteOffset - size) / stride) {
      fail(file_, element,
           "extends past the end of " + idx("bufferViews", v) + " (byteOffset " +
               std::to_string(accessor.byteOffset) + ", " + std::to_string(accessor.count) +
               " elements of " + std::to_string(size) + " bytes, stride " + std::to_string(stride) +
               "; the view has " + std::to_string(length) + " bytes)");
    }
  }
}

// Textures are not read, but an image's path must still follow the rule of every path (a
// missing image only warns, as tinygltf does).
void GltfReader::check_images() const {
  for (size_t i = 0; i < model_.images.size(); ++i) {
    const std::string& uri = model_.images[i].uri;
    if (uri.empty() || is_data_uri(uri)) continue;
    fs::path located;
    bool missing = false;
    const std::string problem = locate_inside(folder_, percent_decode(uri), "the scene folder", &located, &missing);
    if (!problem.empty() && !missing) fail(file_, idx("images", i) + ".uri", problem);
  }
}

const unsigned char* GltfReader::element_data(const tinygltf::Accessor& accessor, size_t i) const {
  const tinygltf::BufferView& view = model_.bufferViews[static_cast<size_t>(accessor.bufferView)];
  const size_t size = element_size(accessor.type, component_size(accessor.componentType));
  const size_t stride = view.byteStride != 0 ? view.byteStride : size;
  return model_.buffers[static_cast<size_t>(view.buffer)].data.data() + view.byteOffset +
         accessor.byteOffset + i * stride;
}

void GltfReader::read_materials() {
  for (size_t i = 0; i < model_.materials.size(); ++i) {
    const tinygltf::Material& m = model_.materials[i];
    const std::string element = idx("materials", i);
    Material material;
    material.name = m.name.empty() ? element : m.name;

    const std::vector<double>& base = m.pbrMetallicRoughness.baseColorFactor;
    const std::string base_element = element + ".pbrMetallicRoughness.baseColorFactor";
    if (base.size() != 4) fail(file_, base_element, "must have 4 values");
    if (!finite(base)) fail(file_, base_element, "is not finite");
    for (size_t c = 0; c < 3; ++c) {
      if (base[c] < 0.0 || base[c] > 1.0)
        fail(file_, base_element, join(base) + ": rgb must be in [0, 1]");
    }
    material.albedo = glm::vec3(static_cast<float>(base[0]), static_cast<float>(base[1]),
                                static_cast<float>(base[2]));
    scene_.materials.push_back(material);

    const std::vector<double>& e = m.emissiveFactor;
    if (e.size() != 3) fail(file_, element + ".emissiveFactor", "must have 3 values");
    if (!finite(e)) fail(file_, element + ".emissiveFactor", "is not finite");
    if (e[0] < 0.0 || e[1] < 0.0 || e[2] < 0.0) {
      fail(file_, element + ".emissiveFactor", join(e) + ": emission may not be negative");
    }
    double strength = 1.0;
    const auto ext = m.extensions.find("KHR_materials_emissive_strength");
    if (ext != m.extensions.end()) {
      const std::string s_element =
          element + ".extensions.KHR_materials_emissive_strength.emissiveStrength";
      if (ext->second.Has("emissiveStrength")) {
        const tinygltf::Value& value = ext->second.Get("emissiveStrength");
        if (!value.IsNumber()) fail(file_, s_element, "is not a number");
        strength = value.GetNumberAsDouble();
        if (!std::isfinite(strength) || strength < 0.0) {
          fail(file_, s_element, num(strength) + ": must be finite and >= 0");
        }
      }
    }
    Emission emission;
    for (int c = 0; c < 3; ++c) {
      const double radiance = e[static_cast<size_t>(c)] * strength;  // in double: no overflow yet
      if (!(radiance <= double{kMaxRadiance})) {
        fail(file_, element,
             "emissiveFactor x emissiveStrength = " + num(radiance) + " exceeds the radiance limit of " +
                 num(kMaxRadiance));
      }
      emission.radiance[c] = static_cast<float>(radiance);
    }
    emission.two_sided = m.doubleSided;
    material_emission_.push_back(emission);
  }
}

// The default scene, else scene 0, else every node that is nobody's child; with the element that
// lists them, for messages.
std::pair<std::vector<int>, std::string> GltfReader::root_nodes() const {
  if (model_.defaultScene >= 0 || !model_.scenes.empty()) {
    const size_t s =
        model_.defaultScene >= 0
            ? checked_index(model_.defaultScene, model_.scenes.size(), "scene", "scenes")
            : 0;
    return {model_.scenes[s].nodes, idx("scenes", s) + ".nodes"};
  }
  std::vector<bool> is_child(model_.nodes.size(), false);
  for (size_t i = 0; i < model_.nodes.size(); ++i) {
    for (int child : model_.nodes[i].children) {
      is_child[checked_index(child, model_.nodes.size(), idx("nodes", i) + ".children", "nodes")] =
          true;
    }
  }
  std::vector<int> roots;
  for (size_t i = 0; i < model_.nodes.size(); ++i) {
    if (!is_child[i]) roots.push_back(static_cast<int>(i));
  }
  return {roots, "nodes"};
}

// The node's translation, rotation and scale (identity where absent); nodes with a matrix are
// handled by local_matrix.
Trs GltfReader::static_trs(size_t i) const {
  const tinygltf::Node& node = model_.nodes[i];
  const std::string element = idx("nodes", i);
  Trs trs;
  if (!node.translation.empty()) {
    const std::vector<double>& t = node.translation;
    if (t.size() != 3) fail(file_, element + ".translation", "must have 3 values");
    if (!finite(t)) fail(file_, element + ".translation", "is not finite");
    trs.translation =
        glm::vec3(static_cast<float>(t[0]), static_cast<float>(t[1]), static_cast<float>(t[2]));
  }
  if (!node.rotation.empty()) {
    const std::vector<double>& r = node.rotation;
    if (r.size() != 4) fail(file_, element + ".rotation", "must have 4 values");
    if (!finite(r)) fail(file_, element + ".rotation", "is not finite");
    // glTF stores x, y, z, w; glm::quat's constructor takes w first.
    glm::quat q(static_cast<float>(r[3]), static_cast<float>(r[0]), static_cast<float>(r[1]),
                static_cast<float>(r[2]));
    const float length = glm::length(q);
    if (!(length > 0.0f)) fail(file_, element + ".rotation", "is not a rotation (zero quaternion)");
    trs.rotation = q / length;
  }
  if (!node.scale.empty()) {
    const std::vector<double>& s = node.scale;
    if (s.size() != 3) fail(file_, element + ".scale", "must have 3 values");
    if (!finite(s)) fail(file_, element + ".scale", "is not finite");
    trs.scale =
        glm::vec3(static_cast<float>(s[0]), static_cast<float>(s[1]), static_cast<float>(s[2]));
  }
  return trs;
}

glm::mat4 GltfReader::local_matrix(size_t i) const {
  const tinygltf::Node& node = model_.nodes[i];
  const std::string element = idx("nodes", i);
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16) fail(file_, element + ".matrix", "must have 16 values");
    if (!finite(node.matrix)) fail(file_, element + ".matrix", "is not finite");
    // glTF matrices are column-major, like glm's.
    glm::mat4 m;
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r)
        m[c][r] = static_cast<float>(node.matrix[static_cast<size_t>(4 * c + r)]);
    }
    if (m[0][3] != 0.0f || m[1][3] != 0.0f || m[2][3] != 0.0f || m[3][3] != 1.0f) {
      fail(file_, element + ".matrix", "is not an affine transform (its last row must be 0 0 0 1)");
    }
    return m;
  }
  const Trs trs = static_trs(i);
  return glm::translate(glm::mat4(1.0f), trs.translation) * glm::mat4_cast(trs.rotation) *
         glm::scale(glm::mat4(1.0f), trs.scale);
}

// Which channels play, and the samplers they animate each node with. Within one animation a node
// property may be animated once (the glTF specification says so); across animations, the first
// animation that animates a property plays and a later one that animates it too is ignored as a
// whole, so that clips of the same nodes are never mixed.
void GltfReader::read_animations() {
  node_samplers_.assign(model_.nodes.size(), NodeSamplers{});
  const auto property = [](size_t node, Path path) {
    return idx("nodes", node) + "." + path_name(path);
  };
  std::map<std::pair<size_t, Path>, std::string> taken;  // node property -> animation playing it
  for (size_t a = 0; a < model_.animations.size(); ++a) {
    const tinygltf::Animation& animation = model_.animations[a];
    const std::string element = idx("animations", a);
    const std::string samplers = element + ".samplers";
    std::map<std::pair<size_t, Path>, size_t> targets;  // node property -> channel
    for (size_t c = 0; c < animation.channels.size(); ++c) {
      const tinygltf::AnimationChannel& channel = animation.channels[c];
      const std::string c_element = element + "." + idx("channels", c);
      checked_index(channel.sampler, animation.samplers.size(), c_element + ".sampler",
                    samplers.c_str());
      Path path = Path::kTranslation;
      if (channel.target_path == "translation") {
        path = Path::kTranslation;
      } else if (channel.target_path == "rotation") {
        path = Path::kRotation;
      } else if (channel.target_path == "scale") {
        path = Path::kScale;
      } else {
        ++(channel.target_path == "weights" ? weight_channels_ : other_channels_);
        continue;
      }
      if (channel.target_node == -1) {  // no target node: an extension's business, or nothing
        ++untargeted_channels_;
        continue;
      }
      const size_t n = checked_index(channel.target_node, model_.nodes.size(),
                                     c_element + ".target.node", "nodes");
      const auto [it, inserted] = targets.emplace(std::make_pair(n, path), c);
      if (!inserted) {
        fail(file_, c_element + ".target",
             "animates " + property(n, path) + ", as " + idx("channels", it->second) +
                 " of the same animation does");
      }
    }
    const auto clash = std::find_if(targets.begin(), targets.end(),
                                    [&](const auto& target) { return taken.count(target.first); });
    if (clash != targets.end()) {
      scene_.warnings.push_back(
          file_ + ": " + element + (animation.name.empty() ? "" : " (\"" + excerpt(animation.name) + "\")") +
          " ignored: it animates " + property(clash->first.first, clash->first.second) + ", as " +
          taken.at(clash->first) +
          " does (only animations that share no node property play together)");
      continue;
    }
    for (const auto& [target, c] : targets) {
      const auto [n, path] = target;
      if (!model_.nodes[n].matrix.empty()) {
        fail(file_, idx("nodes", n) + ".matrix",
             "the node is animated (" + element + "." + idx("channels", c) +
                 "), so it must have translation, rotation and scale rather than a matrix");
      }
      const SamplerPtr sampler =
          read_sampler(a, static_cast<size_t>(animation.channels[c].sampler), path);
      NodeSamplers& node = node_samplers_[n];
      (path == Path::kTranslation ? node.translation
       : path == Path::kRotation  ? node.rotation
                                  : node.scale) = sampler;
      scene_.animation_seconds =
          std::max(scene_.animation_seconds, static_cast<double>(sampler->times.back()));
      taken.emplace(target, element);
    }
  }
}

SamplerPtr GltfReader::read_sampler(size_t a, size_t s, Path path) {
  const auto key = std::make_tuple(a, s, path);
  if (const auto it = samplers_.find(key); it != samplers_.end()) return it->second;
  using Interpolation = NodeAnimation::Sampler::Interpolation;
  const tinygltf::AnimationSampler& in = model_.animations[a].samplers[s];
  const std::string element = idx("animations", a) + "." + idx("samplers", s);
  NodeAnimation::Sampler out;
  if (in.interpolation == "LINEAR" || in.interpolation.empty()) {
    out.interpolation = Interpolation::Linear;
  } else if (in.interpolation == "STEP") {
    out.interpolation = Interpolation::Step;
  } else if (in.interpolation == "CUBICSPLINE") {
    out.interpolation = Interpolation::CubicSpline;
  } else {
    fail(file_, element + ".interpolation",
         "'" + excerpt(in.interpolation) + "' is not LINEAR, STEP or CUBICSPLINE");
  }
  const bool cubic = out.interpolation == Interpolation::CubicSpline;

  // The key times: a float scalar accessor, >= 0 and strictly increasing.
  const size_t ia =
      checked_index(in.input, model_.accessors.size(), element + ".input", "accessors");
  const tinygltf::Accessor& input = model_.accessors[ia];
  const std::string input_name = "input " + idx("accessors", ia);
  if (input.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || input.type != TINYGLTF_TYPE_SCALAR) {
    fail(file_, element, input_name + " must be a float SCALAR accessor (key times in seconds)");
  }
  if (input.sparse.isSparse) fail(file_, element, input_name + ": sparse accessors are not supported");
  if (input.count == 0) fail(file_, element, input_name + " has no keys");
  out.times.assign(input.count, 0.0f);  // no bufferView: all zeros
  for (size_t i = 0; i < input.count; ++i) {
    if (input.bufferView >= 0) std::memcpy(&out.times[i], element_data(input, i), sizeof(float));
    const float t = out.times[i];
    if (!std::isfinite(t) || t < 0.0f) {
      fail(file_, element,
           input_name + " element " + std::to_string(i) + " (" + num(t) +
               ") is not a time >= 0 seconds");
    }
    if (i > 0 && !(t > out.times[i - 1])) {
      fail(file_, element,
           input_name + ": key times must increase, but element " + std::to_string(i) + " (" +
               num(t) + " s) is not after element " + std::to_string(i - 1) + " (" +
               num(out.times[i - 1]) + " s)");
    }
  }

  // The values: float VEC3 for translation and scale; for rotation, float VEC4 or normalized
  // (unsigned) byte or short VEC4, holding unit quaternions x, y, z, w.
  const size_t oa =
      checked_index(in.output, model_.accessors.size(), element + ".output", "accessors");
  const tinygltf::Accessor& output = model_.accessors[oa];
  const std::string output_name = "output " + idx("accessors", oa);
  const bool rotation = path == Path::kRotation;
  const int type = output.componentType;
  const bool normalized_integer =
      output.normalized &&
      (type == TINYGLTF_COMPONENT_TYPE_BYTE || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
       type == TINYGLTF_COMPONENT_TYPE_SHORT || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  const bool float_type = type == TINYGLTF_COMPONENT_TYPE_FLOAT;
  if (rotation && (output.type != TINYGLTF_TYPE_VEC4 || !(float_type || normalized_integer))) {
    fail(file_, element,
         output_name +
             " must be a float VEC4 accessor, or a normalized byte or short one (the sampler "
             "animates a rotation)");
  }
  if (!rotation && (output.type != TINYGLTF_TYPE_VEC3 || !float_type)) {
    fail(file_, element,
         output_name + " must be a float VEC3 accessor (the sampler animates a " +
             path_name(path) + ")");
  }
  if (output.sparse.isSparse) {
    fail(file_, element, output_name + ": sparse accessors are not supported");
  }
  const size_t per_key = cubic ? 3 : 1;
  if (output.count != per_key * input.count) {
    fail(file_, element,
         output_name + " has " + std::to_string(output.count) + " elements, but the " +
             std::to_string(input.count) + " keys of " + input_name + " need " +
             std::to_string(per_key * input.count) +
             (cubic ? " (an in-tangent, a value and an out-tangent per key)" : ""));
  }
  const int components = rotation ? 4 : 3;
  const size_t size = component_size(type);
  out.values.assign(output.count, glm::vec4(0.0f));  // no bufferView: all zeros
  for (size_t i = 0; i < output.count; ++i) {
    glm::vec4& v = out.values[i];
    if (output.bufferView >= 0) {
      const unsigned char* data = element_data(output, i);
      for (int c = 0; c < components; ++c)
        v[c] = component_value(type, data + static_cast<size_t>(c) * size);
    }
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z) || !std::isfinite(v.w)) {
      fail(file_, element, output_name + " element " + std::to_string(i) + " is not finite");
    }
  }
  // Rotation values (not the cubic tangents) must be unit quaternions; rounding is forgiven and
  // normalized away.
  if (rotation) {
    for (size_t k = 0; k < input.count; ++k) {
      glm::vec4& q = out.values[cubic ? 3 * k + 1 : k];
      const float length = glm::length(q);
      if (!(std::abs(length - 1.0f) <= 1e-2f)) {
        fail(file_, element,
             output_name + " element " + std::to_string(cubic ? 3 * k + 1 : k) +
                 " is not a unit quaternion (its length is " + num(length) + ")");
      }
      q /= length;
    }
  }
  auto sampler = std::make_shared<const NodeAnimation::Sampler>(std::move(out));
  samplers_.emplace(key, sampler);
  return sampler;
}

// The chain that places node i, given the chain of its parent (`above`, null if no ancestor is
// animated), its parent's static world matrix and its own local matrix; null if neither it nor
// an ancestor is animated.
NodeAnimationPtr GltfReader::node_animation(size_t i, const glm::mat4& parent,
                                            const glm::mat4& local,
                                            const NodeAnimationPtr& above) const {
  const NodeSamplers& samplers = node_samplers_[i];
  if (!samplers.any() && !above) return nullptr;
  auto out = above ? std::make_shared<NodeAnimation>(*above) : std::make_shared<NodeAnimation>();
  out->source = file_ + ": " + idx("nodes", i);
  if (samplers.any()) {
    NodeAnimation::Node node;
    node.parent = above ? above->below : parent;
    const Trs trs = static_trs(i);
    node.translation = trs.translation;
    node.rotation = trs.rotation;
    node.scale = trs.scale;
    node.translation_sampler = samplers.translation;
    node.rotation_sampler = samplers.rotation;
    node.scale_sampler = samplers.scale;
    out->chain.push_back(std::move(node));
    out->below = glm::mat4(1.0f);
  } else {
    out->below = out->below * local;
  }
  return out;
}

const Geometry& GltfReader::geometry(size_t mesh, size_t prim) {
  const auto key = std::make_pair(mesh, prim);
  if (const auto it = geometry_.find(key); it != geometry_.end()) return it->second;

  const tinygltf::Primitive& p = model_.meshes[mesh].primitives[prim];
  const std::string element = idx("meshes", mesh) + "." + idx("primitives", prim);
  Geometry g;

  const auto position = p.attributes.find("POSITION");
  const size_t pa = checked_index(position->second, model_.accessors.size(),
                                  element + ".attributes.POSITION", "accessors");
  const tinygltf::Accessor& positions = model_.accessors[pa];
  const std::string pa_element = idx("accessors", pa);
  if (positions.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT ||
      positions.type != TINYGLTF_TYPE_VEC3) {
    fail(file_, pa_element, "POSITION must be a float VEC3 accessor");
  }
  if (positions.sparse.isSparse) fail(file_, pa_element, "sparse accessors are not supported");
  g.positions.resize(positions.count, glm::vec3(0.0f));  // no bufferView: all zeros
  if (positions.bufferView >= 0) {
    for (size_t i = 0; i < positions.count; ++i) {
      std::memcpy(&g.positions[i], element_data(positions, i), sizeof(glm::vec3));
      if (!finite(g.positions[i])) {
        fail(file_, pa_element, "element " + std::to_string(i) + " is not a finite position");
      }
    }
  }
  const size_t vertices = g.positions.size();

  std::vector<uint32_t> flat;
  if (p.indices >= 0) {
    const size_t ia =
        checked_index(p.indices, model_.accessors.size(), element + ".indices", "accessors");
    const tinygltf::Accessor& indices = model_.accessors[ia];
    const std::string ia_element = idx("accessors", ia);
    const int type = indices.componentType;
    if (indices.type != TINYGLTF_TYPE_SCALAR || (type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                                                 type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                                                 type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)) {
      fail(file_, ia_element, "indices must be an unsigned byte, short or int SCALAR accessor");
    }
    if (indices.sparse.isSparse) fail(file_, ia_element, "sparse accessors are not supported");
    if (indices.bufferView < 0) fail(file_, ia_element, "indices need a bufferView");
    flat.resize(indices.count);
    for (size_t i = 0; i < indices.count; ++i) {
      const unsigned char* data = element_data(indices, i);
      uint32_t value = 0;
      if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
        value = data[0];
      } else if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
        uint16_t v16 = 0;
        std::memcpy(&v16, data, sizeof v16);
        value = v16;
      } else {
        std::memcpy(&value, data, sizeof value);
      }
      if (value >= vertices) {
        fail(file_, ia_element,
             "element " + std::to_string(i) + " is index " + std::to_string(value) +
                 ", out of range for the " + std::to_string(vertices) + " vertices of " +
                 pa_element);
      }
      flat[i] = value;
    }
  } else {
    flat.resize(vertices);
    for (size_t i = 0; i < vertices; ++i) flat[i] = static_cast<uint32_t>(i);
  }
  if (flat.size() % 3 != 0) {
    fail(file_, element,
         std::to_string(flat.size()) + " vertices (or indices) do not make whole triangles");
  }
  g.indices.reserve(flat.size() / 3);
  for (size_t i = 0; i < flat.size(); i += 3)
    g.indices.emplace_back(flat[i], flat[i + 1], flat[i + 2]);
  return geometry_.emplace(key, std::move(g)).first->second;
}

void GltfReader::add_primitive(size_t node, size_t mesh, size_t prim, const glm::mat4& world,
                               const NodeAnimationPtr& animation) {
  const tinygltf::Primitive& p = model_.meshes[mesh].primitives[prim];
  if (p.mode != TINYGLTF_MODE_TRIANGLES) {
    skipped_primitives_.insert({mesh, prim});
    return;
  }
  // The spec asks that a primitive without positions be skipped, not refused.
  if (p.attributes.count("POSITION") == 0) {
    unpositioned_primitives_.insert({mesh, prim});
    return;
  }
  const std::string element = idx("meshes", mesh) + "." + idx("primitives", prim);
  TriangleMesh out;
  if (p.material >= 0 || p.material < -1) {
    const size_t m =
        checked_index(p.material, model_.materials.size(), element + ".material", "materials");
    out.material = static_cast<int>(m);
    out.emission = material_emission_[m];
  }
  const Geometry& g = geometry(mesh, prim);
  if (g.indices.empty()) return;
  out.indices = g.indices;
  if (animation) {  // placed at each frame by at_frame, which also keeps the front the front
    out.positions = g.positions;
    out.node_animation = animation;
    scene_.meshes.push_back(std::move(out));
    return;
  }
  out.positions.reserve(g.positions.size());
  for (const glm::vec3& position : g.positions) {
    const glm::vec3 w(world * glm::vec4(position, 1.0f));
    if (!finite(w)) fail(file_, idx("nodes", node), "the transformed positions are not finite");
    out.positions.push_back(w);
  }
  // A mirroring transform turns counter-clockwise into clockwise: swap two corners so that the
  // front stays the side glTF calls the front.
  if (glm::determinant(glm::mat3(world)) < 0.0f) {
    for (glm::uvec3& t : out.indices) std::swap(t.y, t.z);
  }
  scene_.meshes.push_back(std::move(out));
}

// glTF cameras look down their local -Z with +Y up.
void GltfReader::read_camera(size_t node, const glm::mat4& world,
                             const NodeAnimationPtr& animation) {
  const size_t c = checked_index(model_.nodes[node].camera, model_.cameras.size(),
                                 idx("nodes", node) + ".camera", "cameras");
  const tinygltf::Camera& camera = model_.cameras[c];
  const std::string element = idx("cameras", c);
  if (camera.type != "perspective") {
    scene_.warnings.push_back(file_ + ": " + element + ": a " + excerpt(camera.type) +
                              " camera is not supported; ignored");
    return;
  }
  const tinygltf::PerspectiveCamera& p = camera.perspective;
  const float fov = static_cast<float>(p.yfov) * 180.0f / kPi;
  if (!std::isfinite(p.yfov) || !(fov > 0.0f && fov < 180.0f)) {
    fail(file_, element + ".perspective.yfov", num(p.yfov) + ": must be in (0, pi) radians");
  }
  Camera out;
  out.fov_y = fov;
  if (!std::isfinite(p.aspectRatio) || p.aspectRatio < 0.0) {
    fail(file_, element + ".perspective.aspectRatio", num(p.aspectRatio) + ": must be > 0");
  }
  if (p.aspectRatio > 0.0) {
    const double width = std::round(out.resolution.y * p.aspectRatio);
    if (width < 1.0 || width > 16384.0) {
      fail(file_, element + ".perspective.aspectRatio",
           num(p.aspectRatio) + " gives an image width outside [1, 16384] at height " +
               std::to_string(out.resolution.y));
    }
    out.resolution.x = static_cast<int>(width);
  }
  const glm::mat3 axes(world);
  const glm::vec3 forward = axes * glm::vec3(0.0f, 0.0f, -1.0f);
  const glm::vec3 up = axes * glm::vec3(0.0f, 1.0f, 0.0f);
  if (!(glm::length(forward) > 0.0f) || !(glm::length(up) > 0.0f) ||
      !(glm::length(glm::cross(forward, up)) > 0.0f)) {
    fail(file_, idx("nodes", node), "the transform of " + element + " is degenerate");
  }
  out.position = glm::vec3(world[3]);
  out.look_at = out.position + glm::normalize(forward);
  out.up = glm::normalize(up);
  if (!finite(out.position) || !finite(out.look_at) || !finite(out.up)) {
    fail(file_, idx("nodes", node), "the transform of " + element + " is not finite");
  }
  out.node_animation = animation;
  scene_.camera = out;
}

// KHR_lights_punctual: a directional light shines down its local -Z, so the sun is towards +Z.
void GltfReader::read_light(size_t node, const glm::mat4& world,
                            const NodeAnimationPtr& animation) {
  const auto ext = model_.nodes[node].extensions.find("KHR_lights_punctual");
  if (ext == model_.nodes[node].extensions.end()) return;
  const std::string element = idx("nodes", node) + ".extensions.KHR_lights_punctual.light";
  const tinygltf::Value& index = ext->second.Get("light");
  if (!index.IsInt()) fail(file_, element, "must be an integer");
  const size_t l = checked_index(index.GetNumberAsInt(), model_.lights.size(), element, "lights");
  const tinygltf::Light& light = model_.lights[l];
  const std::string l_element = "extensions.KHR_lights_punctual." + idx("lights", l);
  if (light.type != "directional") {
    ++other_lights_;
    return;
  }
  if (scene_.sun) {
    ++extra_suns_;
    return;
  }
  std::vector<double> color =
      light.color.empty() ? std::vector<double>{1.0, 1.0, 1.0} : light.color;
  if (color.size() != 3) fail(file_, l_element + ".color", "must have 3 values");
  if (!finite(color) || color[0] < 0.0 || color[1] < 0.0 || color[2] < 0.0) {
    fail(file_, l_element + ".color", join(color) + ": must be finite and >= 0");
  }
  if (!std::isfinite(light.intensity) || light.intensity < 0.0) {
    fail(file_, l_element + ".intensity", num(light.intensity) + ": must be finite and >= 0");
  }
  const glm::vec3 z = glm::mat3(world) * glm::vec3(0.0f, 0.0f, 1.0f);
  if (!(glm::length(z) > 0.0f) || !finite(z)) {
    fail(file_, idx("nodes", node), "the transform of " + l_element + " is degenerate");
  }
  Sun sun;
  sun.direction = glm::normalize(z);
  for (int c = 0; c < 3; ++c) {
    const double irradiance = color[static_cast<size_t>(c)] * light.intensity;  // in double
    if (!(irradiance <= double{kMaxRadiance})) {
      fail(file_, l_element + ".intensity",
           "color x intensity = " + num(irradiance) + " lux exceeds the irradiance limit of " +
               num(kMaxRadiance));
    }
    sun.irradiance[c] = static_cast<float>(irradiance);
  }
  sun.angular_diameter = 0.0f;  // a punctual light is a delta direction
  sun.node_animation = animation;
  scene_.sun = sun;
}

void GltfReader::visit(size_t i, const glm::mat4& world, const NodeAnimationPtr& animation) {
  const tinygltf::Node& node = model_.nodes[i];
  const std::string element = idx("nodes", i);
  if (node.mesh >= 0 || node.mesh < -1) {
    const size_t m = checked_index(node.mesh, model_.meshes.size(), element + ".mesh", "meshes");
    if (node.skin >= 0) ++skinned_instances_;
    const tinygltf::Mesh& mesh = model_.meshes[m];
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      const std::vector<double>& weights = node.weights.empty() ? mesh.weights : node.weights;
      bool morphed = false;
      for (double w : weights) morphed = morphed || w != 0.0;
      if (morphed && !mesh.primitives[p].targets.empty()) ++morphed_instances_;
      add_primitive(i, m, p, world, animation);
    }
  }
  if ((node.camera >= 0 || node.camera < -1) && !scene_.camera) read_camera(i, world, animation);
  read_light(i, world, animation);
}

ImportedScene GltfReader::read() {
  check_extensions();
  check_buffer_views();
  check_accessors();
  check_images();
  read_materials();
  read_animations();

  // Depth-first, children in order (so "the first camera" is well defined), with an explicit
  // stack: a hostile file cannot overflow the call stack, and a node met twice is a cycle or a
  // node with two parents, which glTF forbids.
  // Each entry carries the parent's static world matrix (its pose without animation) and the
  // parent's NodeAnimation (null while no ancestor is animated).
  struct Pending {
    size_t node;
    glm::mat4 parent;
    NodeAnimationPtr animation;
  };
  std::vector<bool> seen(model_.nodes.size(), false);
  std::vector<Pending> stack;
  const auto [roots, roots_element] = root_nodes();
  for (size_t r = roots.size(); r-- > 0;) {
    stack.push_back({checked_index(roots[r], model_.nodes.size(), roots_element, "nodes"),
                     glm::mat4(1.0f), nullptr});
  }
  while (!stack.empty()) {
    const Pending pending = std::move(stack.back());
    stack.pop_back();
    const size_t i = pending.node;
    if (seen[i])
      fail(file_, idx("nodes", i), "is reached twice: the node hierarchy must be a tree");
    seen[i] = true;
    const glm::mat4 local = local_matrix(i);
    const glm::mat4 world = pending.parent * local;
    const NodeAnimationPtr animation = node_animation(i, pending.parent, local, pending.animation);
    visit(i, world, animation);
    const std::vector<int>& children = model_.nodes[i].children;
    for (size_t c = children.size(); c-- > 0;) {
      stack.push_back(
          {checked_index(children[c], model_.nodes.size(), idx("nodes", i) + ".children", "nodes"),
           world, animation});
    }
  }

  const auto warn = [&](size_t count, const std::string& what) {
    if (count > 0) scene_.warnings.push_back(file_ + ": " + std::to_string(count) + " " + what);
  };
  warn(skipped_primitives_.size(), "mesh primitive(s) of a mode other than TRIANGLES skipped");
  warn(unpositioned_primitives_.size(), "mesh primitive(s) without POSITION skipped");
  warn(skinned_instances_,
       "skinned mesh instance(s) placed by their node's transform (skins ignored)");
  warn(morphed_instances_, "mesh instance(s) with morph target weights imported without morphing");
  warn(other_lights_,
       "KHR_lights_punctual point or spot light instance(s) ignored (not supported)");
  warn(extra_suns_,
       "further directional light instance(s) ignored (only the first becomes the sun)");
  warn(weight_channels_,
       "animation channel(s) of morph target weights ignored (morphing is not supported)");
  warn(other_channels_, "animation channel(s) of a path other than translation, rotation, scale "
                        "and weights ignored");
  warn(untargeted_channels_, "animation channel(s) without a target node ignored");
  return std::move(scene_);
}

// --- Before tinygltf sees the file ---

uint32_t le32(const std::vector<unsigned char>& bytes, size_t at) {
  return uint32_t{bytes[at]} | uint32_t{bytes[at + 1]} << 8 | uint32_t{bytes[at + 2]} << 16 |
         uint32_t{bytes[at + 3]} << 24;
}

// A GLB's JSON chunk, after checking the header and every chunk's length against the file:
// tinygltf 2.7 reports a cut-off GLB only as "Invalid glTF binary." and takes a BIN chunk
// whose length runs past the end of the file.
std::string_view glb_json(const std::vector<unsigned char>& bytes, const std::string& name) {
  if (bytes.size() < 20) fail(name, "GLB header", "the file has " + std::to_string(bytes.size()) + " bytes, fewer than a header and a chunk header (20)");
  const uint32_t length = le32(bytes, 8);
  if (length > bytes.size()) {
    fail(name, "GLB header",
         "declares " + std::to_string(length) + " bytes but the file has " +
             std::to_string(bytes.size()) + " (truncated)");
  }
  std::string_view json;
  for (size_t offset = 12, k = 0; offset < length; ++k) {
    const std::string element = "GLB chunk " + std::to_string(k);
    if (length - offset < 8) fail(name, element, "its 8-byte header is cut off by the end of the file");
    const uint32_t chunk = le32(bytes, offset);
    const bool is_json = std::memcmp(bytes.data() + offset + 4, "JSON", 4) == 0;
    if (chunk > length - offset - 8) {
      fail(name, element,
           "declares " + std::to_string(chunk) + " bytes but only " + std::to_string(length - offset - 8) +
               " remain in the file (truncated)");
    }
    if (k == 0) {
      if (!is_json) fail(name, element, "the first chunk must be the JSON chunk");
      json = std::string_view(reinterpret_cast<const char*>(bytes.data()) + offset + 8, chunk);
    }
    offset += 8 + size_t{chunk};
  }
  return json;
}

// What tinygltf 2.7 lets pass without a word: an index of the wrong type ("mesh": "zero") is
// dropped as if absent, a transform of the wrong type is the identity. Checked on the JSON
// itself, with the nesting depth and duplicate keys (parse_json): tinygltf parses values
// recursively, so deep nesting would overflow the stack before it could say anything.
class GltfJsonCheck {
 public:
  explicit GltfJsonCheck(std::string name) : name_(std::move(name)) {}

  nlohmann::json check(std::string_view text) const {
    nlohmann::json root = parse_json(text, name_);
    if (!root.is_object()) return root;  // tinygltf says what is wrong
    index(root, "scene", "scene");
    for (const auto& [i, scene] : objects(root, "scenes")) index_array(scene, "nodes", idx("scenes", i) + ".nodes");
    for (const auto& [i, node] : objects(root, "nodes")) {
      const std::string element = idx("nodes", i);
      for (const char* key : {"mesh", "camera", "skin"}) index(node, key, element + "." + key);
      index_array(node, "children", element + ".children");
      for (const char* key : {"translation", "rotation", "scale", "matrix", "weights"}) {
        if (!node.contains(key)) continue;
        const nlohmann::json& a = node[key];
        bool numbers = a.is_array();
        for (size_t k = 0; numbers && k < a.size(); ++k) numbers = a[k].is_number();
        if (!numbers) fail(name_, element + "." + key, "must be an array of numbers");
      }
    }
    for (const auto& [m, mesh] : objects(root, "meshes")) {
      for (const auto& [p, primitive] : objects(mesh, "primitives")) {
        const std::string element = idx("meshes", m) + "." + idx("primitives", p);
        for (const char* key : {"material", "indices", "mode"}) index(primitive, key, element + "." + key);
        if (primitive.contains("attributes") && primitive["attributes"].is_object()) {
          for (const auto& [attribute, value] : primitive["attributes"].items())
            index_value(value, element + ".attributes." + excerpt(attribute));
        }
      }
    }
    return root;
  }

  // The buffers[i].uri of the JSON, "" if it has none.
  static std::string buffer_uri(const nlohmann::json& root, size_t i) {
    if (!root.is_object() || !root.contains("buffers") || !root["buffers"].is_array() ||
        i >= root["buffers"].size() || !root["buffers"][i].is_object())
      return "";
    const nlohmann::json& b = root["buffers"][i];
    return b.contains("uri") && b["uri"].is_string() ? b["uri"].get<std::string>() : "";
  }

 private:
  // The objects of array `key` of `j`, with their indices (non-objects: tinygltf's business).
  static std::vector<std::pair<size_t, const nlohmann::json&>> objects(const nlohmann::json& j, const char* key) {
    std::vector<std::pair<size_t, const nlohmann::json&>> out;
    if (!j.is_object() || !j.contains(key) || !j[key].is_array()) return out;
    for (size_t i = 0; i < j[key].size(); ++i)
      if (j[key][i].is_object()) out.emplace_back(i, j[key][i]);
    return out;
  }
  void index_value(const nlohmann::json& v, const std::string& element) const {
    // The type only: the ranges are checked where the indices are used.
    if (!v.is_number_integer())
      fail(name_, element, excerpt(v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)) +
                               " is not an index (an integer)");
  }
  void index(const nlohmann::json& j, const char* key, const std::string& element) const {
    if (j.is_object() && j.contains(key)) index_value(j[key], element);
  }
  void index_array(const nlohmann::json& j, const char* key, const std::string& element) const {
    if (!j.is_object() || !j.contains(key)) return;
    const nlohmann::json& a = j[key];
    if (!a.is_array()) fail(name_, element, "must be an array of indices");
    for (size_t i = 0; i < a.size(); ++i) index_value(a[i], element + "[" + std::to_string(i) + "]");
  }

  std::string name_;
};

}  // namespace

ImportedScene import_gltf(const std::filesystem::path& file) {
  const std::string name = file_label(file);
  std::vector<unsigned char> bytes;
  std::string problem;
  if (!read_bytes(file, &bytes, &problem)) throw Error(name + ": " + problem);
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) {
    fail(name, "file", "larger than 4 GiB, which tinygltf cannot read");
  }
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  const nlohmann::json json = GltfJsonCheck(name).check(
      binary ? glb_json(bytes, name)
             : std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));

  FolderFs state;
  const fs::path folder = fs::absolute(file).lexically_normal().parent_path();
  state.folder = folder.string();
  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks(
      tinygltf::FsCallbacks{&fs_file_exists, &fs_expand, &fs_read, nullptr, &state});
  loader.SetImageLoader(&skip_image, nullptr);

  tinygltf::Model model;
  std::string err;
  std::string warn;
  const auto size = static_cast<unsigned int>(bytes.size());
  const bool ok =
      binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), size, state.folder)
             : loader.LoadASCIIFromString(&model, &err, &warn,
                                          reinterpret_cast<const char*>(bytes.data()), size,
                                          state.folder);
  if (!ok) {
    if (is_buffer_error(err)) {
      const size_t b = model.buffers.size();
      const std::string element = idx("buffers", b);
      // A path that breaks the rule of every path says so, rather than tinygltf's "not found".
      const std::string uri = GltfJsonCheck::buffer_uri(json, b);
      if (!uri.empty() && !is_data_uri(uri)) {
        fs::path located;
        bool missing = false;
        const std::string where = locate_inside(folder, percent_decode(uri), "the scene folder", &located, &missing);
        if (!where.empty() && !missing) fail(name, element + ".uri", where);
      }
      fail(name, element, excerpt(one_line(err), 300));
    }
    fail(name, "parse error", err.empty() ? std::string("tinygltf failed") : excerpt(one_line(err), 300));
  }

  GltfReader reader(model, name, folder);
  ImportedScene scene = reader.read();
  std::vector<std::string> warnings;
  for (const std::string& line : lines_of(warn)) warnings.push_back(name + ": " + excerpt(line, 200));
  for (const std::string& line : lines_of(err)) warnings.push_back(name + ": " + excerpt(line, 200));
  warnings.insert(warnings.end(), scene.warnings.begin(), scene.warnings.end());
  scene.warnings = std::move(warnings);
  return scene;
}

}  // namespace dl::detail
