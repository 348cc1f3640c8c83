// Wavefront OBJ/MTL import through tinyobjloader.
//
// tinyobjloader is lenient where the scene format is strict: it reads "nan", "inf" and other
// non-numbers as 0, takes "Kd 0.5" as (0.5, 0, 0), keeps positive face indices past the last vertex
// and triangulates polygons by reading those vertices. So the OBJ and each MTL are checked line by
// line before tinyobjloader sees them, with the line number in every message.

#include "importers.h"
#include "input_checks.h"

#include <directlight/error.h>

#include <tiny_obj_loader.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <exception>
#include <map>
#include <set>
#include <sstream>
#include <string_view>
#include <unordered_map>
#include <utility>

namespace dl::detail {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& file, const std::string& element,
                       const std::string& problem) {
  throw Error(file + ": " + element + ": " + problem);
}

std::string read_text(const fs::path& file) {
  std::string text, problem;
  if (!read_regular_file(file, kMaxMeshFileBytes, &text, &problem))
    throw Error(file_label(file) + ": " + problem);
  return text;
}

// Lines as tinyobjloader splits them ("\n", "\r\n" or a lone "\r"), numbered from 1.
std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  size_t start = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '\n' && text[i] != '\r') continue;
    lines.push_back(text.substr(start, i - start));
    if (text[i] == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
    start = i + 1;
  }
  if (start < text.size()) lines.push_back(text.substr(start));
  return lines;
}

bool is_blank(char c) {
  return c == ' ' || c == '\t';
}

// The statement's keyword and its arguments; a '#' ends the statement (an inline comment).
struct Statement {
  std::string_view keyword;
  std::vector<std::string_view> args;
};

Statement parse_statement(std::string_view line) {
  Statement s;
  size_t i = 0;
  bool first = true;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    if (i == line.size() || line[i] == '#') break;
    const size_t start = i;
    while (i < line.size() && !is_blank(line[i])) ++i;
    const std::string_view token = line.substr(start, i - start);
    if (first) {
      s.keyword = token;
      first = false;
    } else {
      s.args.push_back(token);
    }
  }
  return s;
}

// Strict number parsing: the whole token, in float (tinyobjloader's real_t); false if it is not a
// number, does not fit a float, or is nan/inf.
bool parse_finite(std::string_view token, float* value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

std::string line_element(size_t number) {
  return "line " + std::to_string(number);
}

// --- The OBJ check, before tinyobjloader runs ---

struct UseMtl {
  size_t line;
  std::string name;
};

// Checks every "v" line (three to seven finite numbers) and every vertex index of "f" lines:
// 1..n or -1..-n for the n vertices defined above the face. A forward reference is refused too:
// tinyobjloader triangulates a face when its group ends, reading the vertices read so far, and
// would drop a quad or read past its vertex array for a larger polygon. Returns the usemtl lines.
std::vector<UseMtl> check_obj(const std::vector<std::string_view>& lines, const std::string& file) {
  std::vector<UseMtl> usemtl;
  int64_t vertices = 0;
  for (size_t n = 0; n < lines.size(); ++n) {
    const Statement s = parse_statement(lines[n]);
    if (s.keyword == "v") {
      ++vertices;
      if (s.args.size() < 3 || s.args.size() > 7) {
        fail(file, line_element(n + 1),
             "v: expects x y z (optionally w or r g b), got " + std::to_string(s.args.size()) +
                 " numbers");
      }
      for (std::string_view arg : s.args) {
        float value = 0.0f;
        if (!parse_finite(arg, &value)) {
          fail(file, line_element(n + 1), "v: '" + excerpt(arg) + "' is not a finite number");
        }
      }
    } else if (s.keyword == "f") {
      for (std::string_view arg : s.args) {
        std::string_view index = arg.substr(0, arg.find('/'));
        if (!index.empty() && index.front() == '+') index.remove_prefix(1);
        int64_t i = 0;
        const auto [ptr, ec] = std::from_chars(index.data(), index.data() + index.size(), i);
        if (ec != std::errc() || ptr != index.data() + index.size()) {
          fail(file, line_element(n + 1), "f: '" + excerpt(arg) + "' is not a vertex index");
        }
        if (i == 0 || i > vertices || -i > vertices) {
          fail(file, line_element(n + 1),
               "f: vertex index " + std::to_string(i) + " is out of range (" +
                   std::to_string(vertices) + " vertices defined above it)");
        }
      }
    } else if (s.keyword == "usemtl" && !s.args.empty()) {
      usemtl.push_back({n + 1, std::string(s.args.front())});
    }
  }
  return usemtl;
}

// --- MTL files: found in the OBJ's folder, checked, then parsed by tinyobjloader ---

// Kd and Ke must be exactly three finite numbers; Kd in [0, 1] (an albedo), Ke >= 0 (radiance,
// within the limit that keeps pixels finite).
void check_mtl(const std::string& text, const std::string& file) {
  const std::vector<std::string_view> lines = split_lines(text);
  for (size_t n = 0; n < lines.size(); ++n) {
    const Statement s = parse_statement(lines[n]);
    const bool kd = s.keyword == "Kd";
    if (!kd && s.keyword != "Ke") continue;
    const std::string key(s.keyword);
    if (s.args.size() != 3) {
      fail(file, line_element(n + 1),
           key + ": expects three numbers r g b, got " + std::to_string(s.args.size()));
    }
    for (std::string_view arg : s.args) {
      float value = 0.0f;
      if (!parse_finite(arg, &value)) {
        fail(file, line_element(n + 1),
             key + ": '" + excerpt(arg) + "' is not a finite number");
      }
      if (value < 0.0f)
        fail(file, line_element(n + 1), key + ": " + excerpt(arg) + " is negative");
      if (!kd && value > kMaxRadiance) {
        fail(file, line_element(n + 1),
             "Ke: " + excerpt(arg) + " exceeds the limit of " + number_text(kMaxRadiance) + " per channel");
      }
      if (kd && value > 1.0f) {
        fail(file, line_element(n + 1),
             "Kd: " + excerpt(arg) + " is above 1 (an albedo is in [0, 1])");
      }
    }
  }
}

// tinyobjloader calls this for each mtllib name. Errors are kept and rethrown after LoadObj returns
// rather than thrown through tinyobjloader's parser.
class MtlReader : public tinyobj::MaterialReader {
 public:
  MtlReader(fs::path folder, std::string obj_file)
      : folder_(std::move(folder)), obj_file_(std::move(obj_file)) {}

  bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* names, std::string* warn, std::string* err) override {
    if (error_) return false;
    try {
      // The rule of every path a scene names: inside the naming file's folder, symlinks resolved.
      fs::path path;
      bool missing = false;
      const std::string problem = locate_inside(folder_, name, "the OBJ's folder", &path, &missing);
      if (missing) {
        // Not fatal by itself: a usemtl of a material no MTL defines is refused later.
        if (warn) *warn += "mtllib " + excerpt(name) + ": cannot open " + file_label(folder_ / name) + "\n";
        return false;
      }
      if (!problem.empty()) fail(obj_file_, "mtllib " + excerpt(name), problem);
      const std::string text = read_text(path);
      check_mtl(text, file_label(path));
      std::istringstream in(text);
      tinyobj::LoadMtl(names, materials, &in, warn, err);
      return true;
    } catch (...) {
      error_ = std::current_exception();
      return false;
    }
  }

  void rethrow() const {
    if (error_) std::rethrow_exception(error_);
  }

 private:
  fs::path folder_;
  std::string obj_file_;
  std::exception_ptr error_;
};

void add_warnings(const std::string& text, const std::string& file,
                  std::vector<std::string>* warnings) {
  for (std::string_view line : split_lines(text)) {
    if (line.find_first_not_of(" \t.") != std::string_view::npos) {
      warnings->push_back(file + ": " + excerpt(line, 200));
    }
  }
}

// One output mesh: the vertices its triangles use, re-indexed into its own positions.
struct MeshBuilder {
  std::vector<glm::vec3> positions;
  std::vector<glm::uvec3> indices;
  std::unordered_map<int, uint32_t> remap;  // OBJ vertex index -> index into `positions`

  uint32_t vertex(int obj_index, const std::vector<tinyobj::real_t>& v) {
    const auto [it, inserted] =
        remap.try_emplace(obj_index, static_cast<uint32_t>(positions.size()));
    if (inserted) {
      const size_t i = 3 * static_cast<size_t>(obj_index);
      positions.emplace_back(v[i], v[i + 1], v[i + 2]);
    }
    return it->second;
  }
};

}  // namespace

ImportedScene import_obj(const std::filesystem::path& file) {
  const std::string name = file_label(file);
  const std::string text = read_text(file);
  const std::vector<UseMtl> usemtl = check_obj(split_lines(text), name);

  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn;
  std::string err;
  MtlReader reader(file.parent_path(), name);
  std::istringstream in(text);
  const bool ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &in, &reader,
                                   /*triangulate=*/true, /*default_vcols_fallback=*/false);
  reader.rethrow();
  if (!ok || !err.empty()) {
    std::string message = err.empty() ? std::string("tinyobjloader failed") : err;
    while (!message.empty() && (message.back() == '\n' || message.back() == '\r'))
      message.pop_back();
    fail(name, "parse error", message);
  }

  ImportedScene scene;
  add_warnings(warn, name, &scene.warnings);

  // A usemtl naming no material would silently fall back to the default grey.
  std::set<std::string> defined;
  for (const tinyobj::material_t& m : materials) defined.insert(m.name);
  for (const UseMtl& u : usemtl) {
    if (!defined.count(u.name)) {
      fail(name, line_element(u.line), "usemtl " + excerpt(u.name) + ": no MTL file defines this material");
    }
  }

  for (const tinyobj::material_t& m : materials) {
    Material material;
    material.name = m.name;
    material.albedo = glm::vec3(m.diffuse[0], m.diffuse[1], m.diffuse[2]);
    scene.materials.push_back(material);
  }

  // Defensive: check_obj and tinyobjloader must agree on the vertices.
  const size_t vertex_count = attrib.vertices.size() / 3;
  std::map<int, MeshBuilder> meshes;  // by material id, -1 first: a deterministic order
  for (const tinyobj::shape_t& shape : shapes) {
    const tinyobj::mesh_t& mesh = shape.mesh;
    size_t offset = 0;
    for (size_t f = 0; f < mesh.num_face_vertices.size(); ++f) {
      const size_t n = mesh.num_face_vertices[f];
      if (n != 3 || offset + 3 > mesh.indices.size()) {
        fail(name, "faces", "tinyobjloader returned a face of " + std::to_string(n) + " vertices");
      }
      const int material = f < mesh.material_ids.size() ? mesh.material_ids[f] : -1;
      if (material < -1 || material >= static_cast<int>(materials.size())) {
        fail(name, "faces", "material id " + std::to_string(material) + " out of range");
      }
      MeshBuilder& builder = meshes[material];
      uint32_t tri[3];
      for (size_t k = 0; k < 3; ++k) {
        const int vi = mesh.indices[offset + k].vertex_index;
        if (vi < 0 || static_cast<size_t>(vi) >= vertex_count) {
          fail(name, "faces",
               "vertex index " + std::to_string(vi + 1) + " out of range (" +
                   std::to_string(vertex_count) + " vertices)");
        }
        tri[k] = builder.vertex(vi, attrib.vertices);
      }
      builder.indices.emplace_back(tri[0], tri[1], tri[2]);
      offset += 3;
    }
  }

  for (auto& [material, builder] : meshes) {
    TriangleMesh mesh;
    mesh.positions = std::move(builder.positions);
    mesh.indices = std::move(builder.indices);
    mesh.material = material;
    if (material >= 0) {
      const tinyobj::material_t& m = materials[static_cast<size_t>(material)];
      mesh.emission.radiance = glm::vec3(m.emission[0], m.emission[1], m.emission[2]);
    }
    scene.meshes.push_back(std::move(mesh));
  }
  return scene;
}

}  // namespace dl::detail
