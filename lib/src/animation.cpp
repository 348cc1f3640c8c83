#include <directlight/animation.h>
#include <directlight/error.h>

#include "input_checks.h"

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <climits>
#include <cmath>
#include <sstream>
#include <string>
#include <utility>

namespace dl {
namespace {

using Sampler = NodeAnimation::Sampler;

// Linear interpolation between keys, held constant outside them.
glm::vec3 evaluate(const Track& track, double frame) {
  const auto& f = track.frames;
  if (frame <= f.front()) return track.values.front();
  if (frame >= f.back()) return track.values.back();
  const std::size_t hi = static_cast<std::size_t>(std::upper_bound(f.begin(), f.end(), frame) - f.begin());
  const std::size_t lo = hi - 1;
  const float s = static_cast<float>((frame - f[lo]) / (f[hi] - f[lo]));
  return glm::mix(track.values[lo], track.values[hi], s);
}

bool usable(const Sampler* s) {
  if (s == nullptr || s->times.empty()) return false;
  const std::size_t per_key = s->interpolation == Sampler::Interpolation::CubicSpline ? 3 : 1;
  return s->values.size() / per_key >= s->times.size();
}

// Shortest-path spherical interpolation of unit quaternions (the glTF 2.0 specification's,
// appendix "Interpolation"), in double.
glm::dvec4 slerp(const glm::dvec4& a, glm::dvec4 b, double u) {
  double d = glm::dot(a, b);
  if (d < 0.0) {
    b = -b;
    d = -d;
  }
  if (d > 0.9995) return glm::normalize(glm::mix(a, b, u));  // nearly equal: lerp is exact enough
  const double theta = std::acos(d);
  const double s = std::sin(theta);
  return a * (std::sin((1.0 - u) * theta) / s) + b * (std::sin(u * theta) / s);
}

// The sampler's value at `seconds`; `rotation` asks for a unit quaternion.
glm::vec4 sample(const Sampler& s, double seconds, bool rotation) {
  const bool cubic = s.interpolation == Sampler::Interpolation::CubicSpline;
  const auto key = [&](std::size_t k) { return glm::dvec4(s.values[cubic ? 3 * k + 1 : k]); };
  const std::vector<float>& t = s.times;
  glm::dvec4 out;
  if (!(seconds > static_cast<double>(t.front()))) {
    out = key(0);
  } else if (seconds >= static_cast<double>(t.back())) {
    out = key(t.size() - 1);
  } else {
    const auto after = std::upper_bound(t.begin(), t.end(), seconds,
                                        [](double x, float key_time) { return x < static_cast<double>(key_time); });
    const std::size_t hi = static_cast<std::size_t>(after - t.begin());
    const std::size_t lo = hi - 1;
    const double span = double{t[hi]} - double{t[lo]};
    const double u = (seconds - double{t[lo]}) / span;
    switch (s.interpolation) {
      case Sampler::Interpolation::Step:
        out = key(lo);
        break;
      case Sampler::Interpolation::Linear:
        out = rotation ? slerp(key(lo), key(hi), u) : glm::mix(key(lo), key(hi), u);
        break;
      case Sampler::Interpolation::CubicSpline: {
        // p(u) = (2u^3 - 3u^2 + 1) v_lo + span (u^3 - 2u^2 + u) b_lo + (-2u^3 + 3u^2) v_hi
        //        + span (u^3 - u^2) a_hi, with b the out-tangent and a the in-tangent.
        const double u2 = u * u;
        const double u3 = u2 * u;
        const glm::dvec4 out_tangent(s.values[3 * lo + 2]);
        const glm::dvec4 in_tangent(s.values[3 * hi]);
        out = (2 * u3 - 3 * u2 + 1) * key(lo) + span * (u3 - 2 * u2 + u) * out_tangent +
              (-2 * u3 + 3 * u2) * key(hi) + span * (u3 - u2) * in_tangent;
        break;
      }
    }
  }
  if (rotation) {
    const double length = glm::length(out);
    out = length > 0.0 && std::isfinite(length) ? out / length : glm::dvec4(0, 0, 0, 1);
  }
  return glm::vec4(out);
}

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

void check_fps(double fps) {
  if (!std::isfinite(fps) || !(fps > 0.0))
    throw Error("fps " + number(fps) + ": must be a finite number > 0");
}

bool finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Places what hangs from animated glTF nodes at one time; `when` words the time for messages.
class NodePlacer {
 public:
  NodePlacer(double seconds, std::string when) : seconds_(seconds), when_(std::move(when)) {}

  void place(TriangleMesh& mesh) const {
    const glm::mat4 m = mesh.node_animation->world_matrix(seconds_);
    for (glm::vec3& p : mesh.positions) {
      p = glm::vec3(m * glm::vec4(p, 1.0f));
      if (!finite(p)) fail(*mesh.node_animation, "the transformed positions are not finite");
    }
    // A mirroring matrix turns counter-clockwise into clockwise: keep the front the front.
    if (glm::determinant(glm::mat3(m)) < 0.0f) {
      for (glm::uvec3& t : mesh.indices) std::swap(t.y, t.z);
    }
    mesh.node_animation.reset();
  }

  // glTF cameras look down their local -Z with +Y up.
  void place(Camera& camera) const {
    const glm::mat4 m = camera.node_animation->world_matrix(seconds_);
    const glm::vec3 forward = glm::mat3(m) * glm::vec3(0.0f, 0.0f, -1.0f);
    const glm::vec3 up = glm::mat3(m) * glm::vec3(0.0f, 1.0f, 0.0f);
    const glm::vec3 position(m[3]);
    if (!finite(position) || !finite(forward) || !finite(up) || !(glm::length(forward) > 0.0f) ||
        !(glm::length(up) > 0.0f) || !(glm::length(glm::cross(forward, up)) > 0.0f)) {
      fail(*camera.node_animation, "the camera's transform is degenerate or not finite");
    }
    camera.position = position;
    camera.look_at = position + glm::normalize(forward);
    camera.up = glm::normalize(up);
    camera.node_animation.reset();
  }

  // A directional light shines down its local -Z, so the sun is towards +Z.
  void place(Sun& sun) const {
    const glm::vec3 z = glm::mat3(sun.node_animation->world_matrix(seconds_)) *
                        glm::vec3(0.0f, 0.0f, 1.0f);
    if (!finite(z) || !(glm::length(z) > 0.0f))
      fail(*sun.node_animation, "the directional light's transform is degenerate or not finite");
    sun.direction = glm::normalize(z);
    sun.node_animation.reset();
  }

 private:
  [[noreturn]] void fail(const NodeAnimation& node, const std::string& problem) const {
    throw Error(node.source + ": " + when_ + ": " + problem);
  }

  double seconds_;
  std::string when_;
};

}  // namespace

glm::mat4 NodeAnimation::world_matrix(double seconds) const {
  glm::mat4 m(1.0f);
  for (const Node& node : chain) {
    m = m * node.parent;
    const glm::vec3 t = usable(node.translation_sampler.get())
                            ? glm::vec3(sample(*node.translation_sampler, seconds, false))
                            : node.translation;
    glm::quat r = node.rotation;
    if (usable(node.rotation_sampler.get())) {
      const glm::vec4 q = sample(*node.rotation_sampler, seconds, true);
      r = glm::quat(q.w, q.x, q.y, q.z);  // glTF's x, y, z, w; glm::quat takes w first
    }
    const glm::vec3 s = usable(node.scale_sampler.get())
                            ? glm::vec3(sample(*node.scale_sampler, seconds, false))
                            : node.scale;
    m = m * glm::translate(glm::mat4(1.0f), t) * glm::mat4_cast(r) *
        glm::scale(glm::mat4(1.0f), s);
  }
  return m * below;
}

SceneDescription at_frame(const SceneDescription& scene, double frame, double fps) {
  check_fps(fps);
  if (!std::isfinite(frame)) throw Error("frame " + number(frame) + ": must be a finite number");
  SceneDescription out = scene;

  const double first = scene.animation ? scene.animation->first_frame : 1.0;
  const double seconds = (frame - first) / fps;
  const NodePlacer placer(seconds, "at frame " + number(frame) + " (glTF time " + number(seconds) +
                                       " s at " + number(fps) + " fps)");
  for (TriangleMesh& mesh : out.meshes)
    if (mesh.node_animation) placer.place(mesh);
  if (out.camera.node_animation) placer.place(out.camera);
  if (out.sun && out.sun->node_animation) placer.place(*out.sun);

  using T = Track::Target;
  static const std::vector<Track> kNoTracks;
  for (const Track& track : scene.animation ? scene.animation->tracks : kNoTracks) {
    const glm::vec3 v = evaluate(track, frame);
    switch (track.target) {
      case T::CameraPosition: out.camera.position = v; break;
      case T::CameraLookAt: out.camera.look_at = v; break;
      case T::CameraUp: out.camera.up = v; break;
      case T::CameraFovY: out.camera.fov_y = v.x; break;
      case T::SunDirection:  // a track through zero is refused below
        if (out.sun) out.sun->direction = glm::length(v) > 0 ? glm::normalize(v) : v;
        break;
      case T::SunIrradiance:
        if (out.sun) out.sun->irradiance = v;
        break;
      case T::ShapeTranslate:
        for (auto& m : out.meshes)
          if (m.name == track.shape) m.transform.translate = v;
        for (auto& s : out.spheres)
          if (s.name == track.shape) s.transform.translate = v;
        break;
      case T::ShapeEmission:
        for (auto& m : out.meshes)
          if (m.name == track.shape) m.emission.radiance = v;
        for (auto& s : out.spheres)
          if (s.name == track.shape) s.emission.radiance = v;
        break;
      case T::SphereCenter:
        for (auto& s : out.spheres)
          if (s.name == track.shape) s.center = v;
        break;
    }
  }

  // Every frame, static or animated, must be traceable: a camera track that reaches look_at or
  // turns up along the view would otherwise abort inside Embree.
  const std::string at = " at frame " + number(frame) + ": ";
  const std::string source = scene.source.empty() ? "" : detail::file_label(scene.source) + ": ";
  if (const auto p = detail::camera_problem(out.camera)) throw Error(source + p->element + at + p->what);
  if (out.sun)
    if (const auto p = detail::sun_problem(*out.sun)) throw Error(source + p->element + at + p->what);
  return out;
}

std::pair<int, int> frame_range(const SceneDescription& scene, double fps) {
  check_fps(fps);
  if (scene.animation) return {scene.animation->first_frame, scene.animation->last_frame};
  const double seconds = scene.gltf_animation_seconds;
  if (!(seconds > 0.0) || !std::isfinite(seconds)) return {1, 1};
  const double frames = std::ceil(seconds * fps - 1e-4);
  if (!(frames < static_cast<double>(INT_MAX - 1))) return {1, INT_MAX};
  return {1, 1 + std::max(0, static_cast<int>(frames))};
}

}  // namespace dl
