// The .dlref file (docs/alpha_fitting.md): a 32-byte header, then fixed-size records.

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
// Version 2 adds the scene hash to version 1's header (32 bytes): 8 bytes at offset 32.
constexpr std::uint32_t kVersion = 2;
constexpr std::size_t kHeaderBytesV1 = 32, kHeaderBytes = 40, kRecordHeaderBytes = 16,
                      kEntryBytes = 48;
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

std::size_t record_bytes(std::uint32_t lights) { return kRecordHeaderBytes + lights * kEntryBytes; }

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
constexpr int kModes = 3, kTriangleDensities = 3, kSphereDensities = 3;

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
  std::string out;
  out.reserve(kHeaderBytes + data.size() * record_bytes(data.lights));
  out.append(kMagic, sizeof kMagic);
  put(out, kVersion);
  put(out, static_cast<std::uint32_t>(kFeatureCount));
  put(out, data.lights);
  put(out, encode(data.settings));
  put(out, data.samples);
  put(out, encode_hash(data.scene_hash, path));
  for (std::size_t r = 0; r < data.size(); ++r) {
    const ReferencePoint& pt = data.points[r];
    put(out, pt.frame);
    put(out, pt.x);
    put(out, pt.y);
    put(out, std::uint32_t{0});
    for (const ReferenceEntry& e : data.record(r)) {
      put(out, (e.features.contributes ? kContributes : 0u) | (e.features.is_sun ? kIsSun : 0u));
      for (float v : e.features.value) put(out, v);
      put(out, std::uint32_t{0});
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
  if (version != 1 && version != kVersion)
    throw fail("version " + std::to_string(version) + ", this build reads versions 1 and 2");
  const std::size_t header = version == 1 ? kHeaderBytesV1 : kHeaderBytes;
  if (bytes.size() < header) throw fail("truncated: the version 2 header is 40 bytes");
  if (version >= 2) data.scene_hash = decode_hash(get<std::uint64_t>(p));
  if (features != kFeatureCount)
    throw fail(std::to_string(features) + " features per luminaire, this version has " +
               std::to_string(kFeatureCount));
  if (data.lights == 0) throw fail("0 luminaires per record");
  data.settings = decode(settings, path);
  if (data.samples == 0) throw fail("0 samples behind the moments");
  const std::size_t body = bytes.size() - header, record = record_bytes(data.lights);
  if (body % record != 0)
    throw fail("truncated or padded: " + std::to_string(body) + " bytes after the header is not a " +
               "whole number of " + std::to_string(record) + "-byte records");

  const std::size_t n = body / record;
  data.points.resize(n);
  data.entries.resize(n * data.lights);
  for (std::size_t r = 0; r < n; ++r) {
    const std::string where = "record " + std::to_string(r);
    ReferencePoint& pt = data.points[r];
    pt.frame = get<std::int32_t>(p);
    pt.x = get<std::int32_t>(p);
    pt.y = get<std::int32_t>(p);
    if (get<std::uint32_t>(p) != 0) throw fail(where + ": reserved field is not 0");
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
      if (get<std::uint32_t>(p) != 0) throw fail(at + ": reserved field is not 0");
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
