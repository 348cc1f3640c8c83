// The Embree scene: triangle meshes and native spheres (RTC_GEOMETRY_TYPE_SPHERE_POINT) in one
// BVH, plus the luminaires collected from the same world-space geometry.

#include <directlight/error.h>
#include <directlight/scene.h>

#include "input_checks.h"
#include "ray_offset.h"
#include "sampling_math.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

namespace dl {
namespace {

// Per Embree geometry: what a hit on it needs.
struct GeometryInfo {
  bool is_sphere = false;
  const Material* material = nullptr;
  const PhongBsdf* bsdf = nullptr;   // the material's
  Emission emission;
  std::vector<glm::vec3> positions;  // world space (triangles)
  std::vector<glm::uvec3> indices;
  std::vector<glm::vec3> normals;    // per triangle, unit (computed once, not at every hit)
  glm::vec3 center{0.0f};            // world space (spheres)
  float radius = 0.0f;
  // The luminaire of each triangle (-1 for a degenerate one), or the sphere's; empty if it does
  // not emit.
  std::vector<std::int32_t> luminaires;
};

}  // namespace

struct Scene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<GeometryInfo> geometries;  // indexed by Embree geometry id
  std::vector<Material> materials;
  Material default_material;             // albedo 0.5 grey
  // Each material's reflection, built once: a hit hands it out rather than every sample making
  // its own (PhongBsdf precomputes its lobe choice and its bound).
  std::vector<PhongBsdf> bsdfs;
  PhongBsdf default_bsdf{default_material};
  std::mutex error_mutex;
  std::string error;                     // the first error Embree reported

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  static void on_error(void* user, RTCError code, const char* message) {
    auto* self = static_cast<Impl*>(user);
    std::lock_guard lock(self->error_mutex);
    if (self->error.empty())
      self->error = "Embree error " + std::to_string(static_cast<int>(code)) + ": " +
                    (message ? message : "(no message)");
  }

  void check(const char* what) {
    std::lock_guard lock(error_mutex);
    if (!error.empty()) throw Error(std::string(what) + ": " + error);
  }
};

Scene::Scene(const SceneDescription& description)
    : impl_(std::make_unique<Impl>()), camera_(description.camera) {
  for (const TriangleMesh& mesh : description.meshes)
    if (mesh.node_animation)
      throw Error(description.source + ": the scene has glTF node animations: place them with "
                                       "dl::at_frame before building a dl::Scene");
  // What cannot be traced is refused here, whoever built the description: Embree aborts on rays
  // beyond its coordinate bound, and radiometry that overflows float gives Inf or NaN pixels.
  const std::string source = description.source.empty() ? "" : detail::file_label(description.source) + ": ";
  const auto shape = [&](const std::string& name, const char* kind, std::size_t i) {
    return name.empty() ? std::string(kind) + "[" + std::to_string(i) + "] (unnamed)"
                        : "shape '" + excerpt(name) + "'";
  };
  if (const auto p = detail::camera_problem(description.camera))
    throw Error(source + p->element + ": " + p->what);
  if (description.sun)
    if (const auto p = detail::sun_problem(*description.sun)) throw Error(source + p->element + ": " + p->what);
  Impl& s = *impl_;
  s.device = rtcNewDevice(nullptr);
  if (!s.device) throw Error("cannot create the Embree device");
  rtcSetDeviceErrorFunction(s.device, &Impl::on_error, &s);
  s.scene = rtcNewScene(s.device);
  rtcSetSceneFlags(s.scene, RTC_SCENE_FLAG_ROBUST);  // watertight: no leaks between triangles
  rtcSetSceneBuildQuality(s.scene, RTC_BUILD_QUALITY_HIGH);
  s.materials = description.materials;
  s.bsdfs.reserve(s.materials.size());
  for (const Material& m : s.materials) s.bsdfs.emplace_back(m);
  auto material = [&](int index) {
    return index >= 0 ? &s.materials[static_cast<std::size_t>(index)] : &s.default_material;
  };
  auto bsdf = [&](int index) {
    return index >= 0 ? &s.bsdfs[static_cast<std::size_t>(index)] : &s.default_bsdf;
  };

  std::vector<LuminaireShape> luminaires;
  std::vector<std::string> owner_names;  // the emissive shapes, for messages
  std::vector<std::size_t> owners;       // per luminaire: its shape in owner_names
  for (std::size_t mesh_index = 0; mesh_index < description.meshes.size(); ++mesh_index) {
    const TriangleMesh& mesh = description.meshes[mesh_index];
    if (mesh.indices.empty()) continue;
    GeometryInfo info;
    info.material = material(mesh.material);
    info.bsdf = bsdf(mesh.material);
    info.emission = mesh.emission;
    const glm::mat4 m = mesh.transform.matrix();
    const bool mirrored = glm::determinant(glm::mat3(m)) < 0;  // keep the front the front
    for (const glm::vec3& p : mesh.positions) info.positions.push_back(glm::vec3(m * glm::vec4(p, 1)));
    for (glm::uvec3 t : mesh.indices) info.indices.push_back(mirrored ? glm::uvec3(t.x, t.z, t.y) : t);
    info.normals.reserve(info.indices.size());
    for (const glm::uvec3 t : info.indices) {
      const glm::vec3 p0 = info.positions[t.x];
      info.normals.push_back(glm::normalize(glm::cross(info.positions[t.y] - p0, info.positions[t.z] - p0)));
    }
    if (std::string p = detail::placement_problem(info.positions); !p.empty())
      throw Error(source + shape(mesh.name, "meshes", mesh_index) + ": " + p);
    if (std::string p = detail::radiance_problem(mesh.emission.radiance); !p.empty())
      throw Error(source + shape(mesh.name, "meshes", mesh_index) + ": emission " + p);

    RTCGeometry g = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), info.positions.size()));
    auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), info.indices.size()));
    s.check("creating a triangle mesh");
    for (std::size_t i = 0; i < info.positions.size(); ++i)
      for (int c = 0; c < 3; ++c) v[3 * i + c] = info.positions[i][c];
    for (std::size_t i = 0; i < info.indices.size(); ++i)
      for (int c = 0; c < 3; ++c) idx[3 * i + c] = info.indices[i][c];
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(s.scene, g, static_cast<unsigned>(s.geometries.size()));
    rtcReleaseGeometry(g);
    triangle_count_ += info.indices.size();

    if (mesh.emission.is_emissive()) {
      owner_names.push_back(shape(mesh.name, "meshes", mesh_index));
      for (const glm::uvec3& t : info.indices) {
        TriangleLuminaire l;
        l.p0 = info.positions[t.x];
        l.e1 = info.positions[t.y] - l.p0;
        l.e2 = info.positions[t.z] - l.p0;
        const glm::vec3 c = glm::cross(l.e1, l.e2);
        l.area = 0.5f * glm::length(c);
        if (!(l.area > 0.0f)) {  // degenerate after the transform: carries nothing
          info.luminaires.push_back(-1);
          continue;
        }
        l.normal = glm::normalize(c);
        l.emission = mesh.emission;
        info.luminaires.push_back(static_cast<std::int32_t>(luminaires.size()));
        luminaires.emplace_back(l);
        owners.push_back(owner_names.size() - 1);
      }
    }
    s.geometries.push_back(std::move(info));
  }

  for (std::size_t sphere_index = 0; sphere_index < description.spheres.size(); ++sphere_index) {
    const Sphere& sphere = description.spheres[sphere_index];
    GeometryInfo info;
    info.is_sphere = true;
    info.material = material(sphere.material);
    info.bsdf = bsdf(sphere.material);
    info.emission = sphere.emission;
    info.center = glm::vec3(sphere.transform.matrix() * glm::vec4(sphere.center, 1));
    info.radius = sphere.radius * std::abs(sphere.transform.scale.x);
    if (std::string p = detail::placement_problem(info.center, info.radius); !p.empty())
      throw Error(source + shape(sphere.name, "spheres", sphere_index) + ": " + p);
    if (std::string p = detail::radiance_problem(sphere.emission.radiance); !p.empty())
      throw Error(source + shape(sphere.name, "spheres", sphere_index) + ": emission " + p);
    RTCGeometry g = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
    s.check("creating a sphere");
    v[0] = info.center.x;
    v[1] = info.center.y;
    v[2] = info.center.z;
    v[3] = info.radius;
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(s.scene, g, static_cast<unsigned>(s.geometries.size()));
    rtcReleaseGeometry(g);
    ++sphere_count_;
    if (sphere.emission.is_emissive()) {
      info.luminaires.push_back(static_cast<std::int32_t>(luminaires.size()));
      luminaires.emplace_back(SphereLuminaire{info.center, info.radius, sphere.emission});
      owner_names.push_back(shape(sphere.name, "spheres", sphere_index));
      owners.push_back(owner_names.size() - 1);
    }
    s.geometries.push_back(std::move(info));
  }

  if (description.sun && description.sun->irradiance != glm::vec3(0.0f)) {
    const Sun& sun = *description.sun;
    SunLuminaire l;
    l.direction = glm::normalize(sun.direction);
    l.irradiance = sun.irradiance;
    const float half = glm::radians(0.5f * sun.angular_diameter);
    l.cos_half_angle = half > 0.0f ? std::cos(half) : 1.0f;
    l.one_minus_cos = 2.0f * std::sin(0.5f * half) * std::sin(0.5f * half);
    // A uniform cone of radiance L gives irradiance L pi sin^2(half) on a surface facing it.
    l.radiance = half > 0.0f ? sun.irradiance / (detail::kPi * std::sin(half) * std::sin(half))
                             : glm::vec3(0.0f);
    luminaires.emplace_back(l);
    owner_names.push_back("sun");
    owners.push_back(owner_names.size() - 1);
  }

  rtcCommitScene(s.scene);
  s.check("building the scene");
  RTCBounds b;
  rtcGetSceneBounds(s.scene, &b);
  if (b.lower_x <= b.upper_x)
    bounding_radius_ = 0.5f * glm::length(glm::vec3(b.upper_x - b.lower_x, b.upper_y - b.lower_y,
                                                    b.upper_z - b.lower_z));
  // The sun counts with what it delivers over the scene's cross-section.
  lights_ = LightSet(std::move(luminaires), {}, detail::kPi * bounding_radius_ * bounding_radius_);
  // Radiance within its bound can still give a power that overflows: radiance times a vast area.
  double total = 0.0;
  for (std::size_t i = 0; i < lights_.size(); ++i) {
    const glm::dvec3 power(lights_.power(i));
    for (int c = 0; c < 3; ++c) {
      if (!(power[c] <= double{std::numeric_limits<float>::max()}))
        throw Error(source + owner_names[owners[i]] + ": its emitted power (radiance times area) overflows a float");
      total += power[c];
    }
    if (!(total <= detail::kMaxPower))
      throw Error(source + owner_names[owners[i]] + ": the luminaires' total emitted power exceeds the limit of " +
                  detail::number_text(detail::kMaxPower) + " W (radiance times area)");
  }
}

Scene::~Scene() = default;
Scene::Scene(Scene&&) noexcept = default;
Scene& Scene::operator=(Scene&&) noexcept = default;

namespace {

RTCRay embree_ray(const Ray& ray) {
  RTCRay r;
  r.org_x = ray.origin.x;
  r.org_y = ray.origin.y;
  r.org_z = ray.origin.z;
  r.dir_x = ray.direction.x;
  r.dir_y = ray.direction.y;
  r.dir_z = ray.direction.z;
  r.tnear = 0.0f;
  r.tfar = ray.tmax;
  r.time = 0.0f;
  r.mask = ~0u;
  r.id = 0;
  r.flags = 0;
  return r;
}

RTCRayHit embree_ray_hit(const Ray& ray) {
  RTCRayHit rh;
  rh.ray = embree_ray(ray);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

// Rays per call of Embree's stream API: the arrays live on the stack.
constexpr std::size_t kStream = 64;

// Fills `out` in place: built as a temporary and copied, the hit went through the stack in
// pieces that the copy read back whole (store-forwarding stalls, 10 % of a render's time).
void surface_hit(const std::vector<GeometryInfo>& geometries, const Ray& ray, const RTCRayHit& rh,
                 std::optional<SurfaceHit>& out) {
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
    out.reset();
    return;
  }
  const GeometryInfo& g = geometries[rh.hit.geomID];
  SurfaceHit& hit = out.emplace();
  hit.t = rh.ray.tfar;
  hit.geometry = rh.hit.geomID;
  hit.primitive = rh.hit.primID;
  hit.material = g.material;
  hit.bsdf = g.bsdf;
  hit.emission = &g.emission;
  if (!g.luminaires.empty()) hit.luminaire = g.luminaires[g.is_sphere ? 0 : rh.hit.primID];
  if (g.is_sphere) {
    // Re-project onto the sphere: o + t d carries the error of t times |d|.
    const glm::vec3 p = ray.origin + hit.t * ray.direction;
    hit.normal = glm::normalize(p - g.center);
    hit.point = g.center + g.radius * hit.normal;
  } else {
    // Barycentric interpolation is exact to the triangle's own float error.
    const glm::uvec3 t = g.indices[rh.hit.primID];
    const glm::vec3 p0 = g.positions[t.x], e1 = g.positions[t.y] - p0, e2 = g.positions[t.z] - p0;
    hit.point = p0 + rh.hit.u * e1 + rh.hit.v * e2;
    hit.normal = g.normals[rh.hit.primID];
  }
}

}  // namespace

std::optional<SurfaceHit> Scene::intersect(const Ray& ray) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh = embree_ray_hit(ray);
  rtcIntersect1(impl_->scene, &context, &rh);
  std::optional<SurfaceHit> hit;
  surface_hit(impl_->geometries, ray, rh, hit);
  return hit;
}

bool Scene::occluded(const Ray& ray) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r = embree_ray(ray);
  rtcOccluded1(impl_->scene, &context, &r);
  return r.tfar < 0.0f;  // Embree marks an occluded ray with tfar = -inf
}

void Scene::intersect(std::span<const Ray> rays, std::span<std::optional<SurfaceHit>> hits,
                      bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRayHit rh[kStream];
  for (std::size_t i0 = 0; i0 < rays.size(); i0 += kStream) {
    const std::size_t n = std::min(kStream, rays.size() - i0);
    for (std::size_t i = 0; i < n; ++i) rh[i] = embree_ray_hit(rays[i0 + i]);
    rtcIntersect1M(impl_->scene, &context, rh, static_cast<unsigned>(n), sizeof(RTCRayHit));
    for (std::size_t i = 0; i < n; ++i) surface_hit(impl_->geometries, rays[i0 + i], rh[i], hits[i0 + i]);
  }
}

void Scene::occluded(std::span<const Ray> rays, std::span<bool> blocked, bool coherent) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRay r[kStream];
  for (std::size_t i0 = 0; i0 < rays.size(); i0 += kStream) {
    const std::size_t n = std::min(kStream, rays.size() - i0);
    for (std::size_t i = 0; i < n; ++i) r[i] = embree_ray(rays[i0 + i]);
    rtcOccluded1M(impl_->scene, &context, r, static_cast<unsigned>(n), sizeof(RTCRay));
    for (std::size_t i = 0; i < n; ++i) blocked[i0 + i] = r[i].tfar < 0.0f;
  }
}

Ray Scene::spawn(const glm::vec3& p, const glm::vec3& n, const glm::vec3& dir) {
  Ray r;
  detail::spawn(p, n, dir, r);
  return r;
}

Ray Scene::spawn_to(const glm::vec3& p, const glm::vec3& n, const glm::vec3& target,
                    const glm::vec3& target_normal) {
  Ray r;
  detail::spawn_to(p, n, target, target_normal, r);
  return r;
}

glm::vec3 Scene::emitted(const SurfaceHit& hit, const glm::vec3& ray_direction) const {
  if (!hit.emission->is_emissive()) return glm::vec3(0.0f);
  const float cos_theta = -glm::dot(hit.normal, ray_direction) / glm::length(ray_direction);
  return emitted_radiance(*hit.emission, cos_theta);
}

}  // namespace dl
