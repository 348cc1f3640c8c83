// The .dlref file (docs/alpha_fitting.md): a header (version 3: 48 bytes and the tree's lane
// tables), then fixed-size records.

#include <directlight/error.h>
#include <directlight/file_io.h>
#include <directlight/reference_data.h>

#include <bit>
#include <cmath>
#include <cstring>

namespace dl {
namespace {

static_assert(std::endian::native == std::endian::little, "the .dlref layout is little-endian");

constexpr char kMagic[8] = {'D', 'L', 'R', 'E', 'F', 'D', 'A', 'T'};
// Version 2 adds the scene hash to version 1's header (32 bytes): 8 bytes at offset 32. Version 3
// adds the tree's leaf size and lane count (8 bytes at 40) and its lane tables after the header,
// each record's position and the tree's terms there, and each entry's tree_below (in the
// reserved word at 28).
constexpr std::uint32_t kVersion = 3;
constexpr std::size_t kHeaderBytesV1 = 32, kHeaderBytesV2 = 40, kHeaderBytes = 48,
                      kRecordHeaderBytes = 16, kPositionBytes = 12, kEntryBytes = 48;
constexpr std::uint32_t kContributes = 1u, kIsSun = 2u;

template <typename T>
void put(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

template <typename T>
T get(const char*& p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  p += sizeof(T);
  return v;
}

// Version 3 records add the position and, with tree terms, 1 + lanes floats.
std::size_t record_bytes(std::uint32_t version, std::uint32_t lights, bool tree, std::size_t lanes) {
  const std::size_t extra = version >= 3 ? kPositionBytes + (tree ? 4 * (1 + lanes) : 0) : 0;
  return kRecordHeaderBytes + extra + lights * kEntryBytes;
}

// A tree term: an importance or value >= 0, or -1.
bool valid_term(float v) { return std::isfinite(v) && (v >= 0.0f || v == -1.0f); }

// The 16 hex digits of a scene hash as a number, 0 for none.
std::uint64_t encode_hash(const std::string& hex, const std::string& path) {
  if (hex.empty()) return 0;
  std::uint64_t v = 0;
  for (char c : hex) {
    const int d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
    if (d < 0 || hex.size() != 16) throw Error(path + ": scene hash '" + excerpt(hex) + "' is not 16 hex digits");
    v = v << 4 | static_cast<std::uint64_t>(d);
  }
  return v;
}

std::string decode_hash(std::uint64_t v) {
  if (v == 0) return {};
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string hex(16, '0');
  for (int k = 15; k >= 0; --k, v >>= 4) hex[static_cast<std::size_t>(k)] = kDigits[v & 0xf];
  return hex;
}

// The settings word at offset 20: bytes 0-2 the mode, triangle and sphere density, each its
// enumerator + 1; all 0: not recorded.
constexpr int kModes = 3, kTriangleDensities = 4, kSphereDensities = 3;

std::uint32_t encode(const std::optional<ReferenceSettings>& s) {
  if (!s) return 0;
  return (static_cast<std::uint32_t>(s->mode) + 1) |
         (static_cast<std::uint32_t>(s->triangles) + 1) << 8 |
         (static_cast<std::uint32_t>(s->spheres) + 1) << 16;
}

std::optional<ReferenceSettings> decode(std::uint32_t word, const std::string& path) {
  if (word == 0) return std::nullopt;
  const std::uint32_t m = word & 0xff, t = word >> 8 & 0xff, s = word >> 16 & 0xff;
  if (word >> 24 != 0 || m < 1 || m > kModes || t < 1 || t > kTriangleDensities || s < 1 ||
      s > kSphereDensities)
    throw Error(path + ": the header's settings word " + std::to_string(word) +
                " is not a mode, a triangle density and a sphere density");
  return ReferenceSettings{static_cast<EstimatorMode>(m - 1), static_cast<TriangleSampling>(t - 1),
                           static_cast<SphereSampling>(s - 1)};
}

}  // namespace

std::string to_string(const ReferenceSettings& s) {
  return std::string(to_string(s.mode)) + ", " + std::string(to_string(s.triangles)) + ", " +
         std::string(to_string(s.spheres));
}

void write_reference_data(const std::string& path, const ReferenceData& data) {
  if (data.lights == 0) throw Error(path + ": reference data with no luminaires");
  if (data.entries.size() != data.points.size() * data.lights)
    throw Error(path + ": reference data has " + std::to_string(data.entries.size()) +
                " entries for " + std::to_string(data.points.size()) + " records");
  const bool tree = !data.lane_of.empty();
  const std::size_t lanes = data.lanes();
  if (tree && (data.lane_of.size() != data.lights || data.tree_leaf_size == 0 ||
               lanes > static_cast<std::size_t>(kMaxVisibilityLanes) ||
               data.tree_terms.size() != data.size() * (1 + lanes)))
    throw Error(path + ": the tree terms' sizes do not match the lanes, luminaires and records");
  if (!tree && (lanes > 0 || !data.tree_terms.empty()))
    throw Error(path + ": tree terms without each luminaire's lane");
  std::string out;
  out.reserve(kHeaderBytes + 4 * (lanes + data.lane_of.size()) +
              data.size() * record_bytes(kVersion, data.lights, tree, lanes));
  out.append(kMagic, sizeof kMagic);
  put(out, kVersion);
  put(out, static_cast<std::uint32_t>(kFeatureCount));
  put(out, data.lights);
  put(out, encode(data.settings));
  put(out, data.samples);
  put(out, encode_hash(data.scene_hash, path));
  put(out, tree ? data.tree_leaf_size : 0u);
  put(out, static_cast<std::uint32_t>(lanes));
  for (std::int32_t v : data.lane_parent) put(out, v);
  for (std::int32_t v : data.lane_of) put(out, v);
  for (std::size_t r = 0; r < data.size(); ++r) {
    const ReferencePoint& pt = data.points[r];
    put(out, pt.frame);
    put(out, pt.x);
    put(out, pt.y);
    put(out, std::uint32_t{0});
    for (int a = 0; a < 3; ++a) put(out, pt.position[a]);
    for (float v : data.terms(r)) put(out, v);
    for (const ReferenceEntry& e : data.record(r)) {
      put(out, (e.features.contributes ? kContributes : 0u) | (e.features.is_sun ? kIsSun : 0u));
      for (float v : e.features.value) put(out, v);
      put(out, e.tree_below);
      put(out, e.m1);
      put(out, e.m2);
    }
  }
  write_file(path, out);
}

ReferenceData read_reference_data(const std::string& path) {
  // Only a regular file, read no further than its size (file_io.h): never a FIFO or /dev/zero.
  const std::string bytes = read_file(path);
  auto fail = [&](const std::string& what) -> Error { return Error(path + ": " + what); };

  if (bytes.size() < kHeaderBytesV1 || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    throw fail("not a directlight reference data file (no DLREFDAT header)");
  const char* p = bytes.data() + sizeof kMagic;
  const auto version = get<std::uint32_t>(p);
  const auto features = get<std::uint32_t>(p);
  ReferenceData data;
  data.lights = get<std::uint32_t>(p);
  const auto settings = get<std::uint32_t>(p);
  data.samples = get<std::uint64_t>(p);
  if (version < 1 || version > kVersion)
    throw fail("version " + std::to_string(version) + ", this build reads versions 1 to 3");
  std::size_t header = version == 1 ? kHeaderBytesV1 : version == 2 ? kHeaderBytesV2 : kHeaderBytes;
  if (bytes.size() < header)
    throw fail("truncated: the version " + std::to_string(version) + " header is " + std::to_string(header) + " bytes");
  if (version >= 2) data.scene_hash = decode_hash(get<std::uint64_t>(p));
  std::uint32_t lanes = 0;
  if (version >= 3) {
    data.has_positions = true;
    data.tree_leaf_size = get<std::uint32_t>(p);
    lanes = get<std::uint32_t>(p);
    if (data.tree_leaf_size > 64) throw fail("tree leaf size " + std::to_string(data.tree_leaf_size) + " is above 64");
    if (lanes > static_cast<std::uint32_t>(kMaxVisibilityLanes) || (data.tree_leaf_size == 0 && lanes != 0))
      throw fail(std::to_string(lanes) + " weighted lanes (at most " + std::to_string(kMaxVisibilityLanes) +
                 ", and none without a tree)");
  }
  const bool tree = data.tree_leaf_size > 0;
  if (features != kFeatureCount)
    throw fail(std::to_string(features) + " features per luminaire, this version has " +
               std::to_string(kFeatureCount));
  if (data.lights == 0) throw fail("0 luminaires per record");
  data.settings = decode(settings, path);
  if (data.samples == 0) throw fail("0 samples behind the moments");
  if (tree) {
    // The lane tables: parents before their children, two levels; lanes of existing lanes.
    const std::size_t tables = 4 * (std::size_t{lanes} + data.lights);
    if (bytes.size() - header < tables) throw fail("truncated: the header's lane tables are " + std::to_string(tables) + " bytes");
    header += tables;
    for (std::uint32_t l = 0; l < lanes; ++l) {
      const auto parent = get<std::int32_t>(p);
      if (parent < -1 || parent >= static_cast<std::int32_t>(l) ||
          (parent >= 0 && data.lane_parent[static_cast<std::size_t>(parent)] != -1))
        throw fail("lane " + std::to_string(l) + ": parent " + std::to_string(parent) +
                   " is not -1 or an earlier root lane");
      data.lane_parent.push_back(parent);
    }
    for (std::uint32_t i = 0; i < data.lights; ++i) {
      const auto lane = get<std::int32_t>(p);
      if (lane < -1 || lane >= static_cast<std::int32_t>(lanes))
        throw fail("luminaire " + std::to_string(i) + ": lane " + std::to_string(lane) + " is not -1 or a lane");
      data.lane_of.push_back(lane);
    }
  }
  const std::size_t body = bytes.size() - header, record = record_bytes(version, data.lights, tree, lanes);
  if (body % record != 0)
    throw fail("truncated or padded: " + std::to_string(body) + " bytes after the header is not a " +
               "whole number of " + std::to_string(record) + "-byte records");

  const std::size_t n = body / record;
  data.points.resize(n);
  data.entries.resize(n * data.lights);
  if (tree) data.tree_terms.resize(n * (1 + std::size_t{lanes}));
  for (std::size_t r = 0; r < n; ++r) {
    const std::string where = "record " + std::to_string(r);
    ReferencePoint& pt = data.points[r];
    pt.frame = get<std::int32_t>(p);
    pt.x = get<std::int32_t>(p);
    pt.y = get<std::int32_t>(p);
    if (get<std::uint32_t>(p) != 0) throw fail(where + ": reserved field is not 0");
    if (version >= 3) {
      for (int a = 0; a < 3; ++a) pt.position[a] = get<float>(p);
      if (!std::isfinite(pt.position.x) || !std::isfinite(pt.position.y) || !std::isfinite(pt.position.z))
        throw fail(where + ": the position is not finite");
    }
    if (tree) {
      float* terms = data.tree_terms.data() + r * (1 + std::size_t{lanes});
      for (std::uint32_t k = 0; k <= lanes; ++k) {
        terms[k] = get<float>(p);
        if (!valid_term(terms[k]))
          throw fail(where + ": tree term " + std::to_string(k) + " is " + std::to_string(terms[k]) +
                     ", not a finite value >= 0 (or -1)");
      }
    }
    for (std::uint32_t i = 0; i < data.lights; ++i) {
      const std::string at = where + ", luminaire " + std::to_string(i);
      ReferenceEntry& e = data.entries[r * data.lights + i];
      const auto flags = get<std::uint32_t>(p);
      if (flags & ~(kContributes | kIsSun)) throw fail(at + ": unknown flag bits");
      e.features.contributes = flags & kContributes;
      e.features.is_sun = flags & kIsSun;
      for (int k = 0; k < kFeatureCount; ++k) {
        const float v = get<float>(p);
        if (!std::isfinite(v) || (v < 0.0f && v != kUndefined))
          throw fail(at + ": feature '" + std::string(kFeatureNames[k]) + "' is " +
                     std::to_string(v) + ", not a finite value >= 0 (or -1, undefined)");
        e.features.value[k] = v;
      }
      if (version >= 3) {
        e.tree_below = get<float>(p);
        if (!(e.tree_below >= 0.0f && e.tree_below <= 1.001f))
          throw fail(at + ": tree_below " + std::to_string(e.tree_below) + " is not a probability");
        if (!tree && e.tree_below != 0.0f) throw fail(at + ": tree_below without tree terms");
      } else if (get<std::uint32_t>(p) != 0) {
        throw fail(at + ": reserved field is not 0");
      }
      e.m1 = get<double>(p);
      e.m2 = get<double>(p);
      if (!std::isfinite(e.m1) || !std::isfinite(e.m2))
        throw fail(at + ": a moment is not finite");
      if (e.m1 < 0.0 || e.m2 < 0.0) throw fail(at + ": a moment is negative");
      // Both are means over the same samples, so m2 >= m1^2 holds up to rounding.
      if (e.m2 < e.m1 * e.m1 * (1.0 - 1e-9))
        throw fail(at + ": second moment below the squared first (not moments of one sample set)");
      if (!e.features.contributes && (e.m1 != 0.0 || e.m2 != 0.0))
        throw fail(at + ": moments on a luminaire that does not contribute");
    }
  }
  return data;
}

}  // namespace dl
