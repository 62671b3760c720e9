#include "treekit/skin/skin_io.h"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

static_assert(std::endian::native == std::endian::little, ".skin I/O assumes a little-endian host");

constexpr std::array<unsigned char, 8> kMagic = {0x89, 'T', 'K', 'S', '\r', '\n', 0x1a, '\n'};
constexpr std::size_t kHeaderBytes = 56;
// Corner UVs (Mesh::corner_uvs) came later: a file without the flag reads as it always has.
constexpr std::uint32_t kFlagNormals = 1, kFlagUvs = 2, kFlagCornerUvs = 4;
constexpr std::size_t kCornerUvBytes = 3 * sizeof(glm::vec2);  // a triangle's
constexpr std::size_t kInfluenceBytes = 24;

struct Header {
  std::uint32_t version = kSkinFileVersion;
  std::uint32_t flags = 0;
  std::uint32_t tree_checksum = 0;
  std::uint32_t branch_count = 0;
  std::uint32_t vertex_count = 0;
  std::uint32_t triangle_count = 0;
  std::uint32_t influence_count = 0;
  std::uint64_t payload_bytes = 0;
  std::uint32_t payload_crc = 0;
};

class Writer {
 public:
  explicit Writer(std::vector<std::byte>& out) : out_(out) {}
  template <class T>
  void put(const T& v) {
    put_bytes(&v, sizeof(T));
  }
  void put_bytes(const void* data, std::size_t n) {
    if (n == 0) return;
    const std::size_t at = out_.size();
    out_.resize(at + n);
    std::memcpy(out_.data() + at, data, n);
  }

 private:
  std::vector<std::byte>& out_;
};

class Reader {
 public:
  Reader(std::span<const std::byte> bytes, std::string_view source) : bytes_(bytes), source_(source) {}
  template <class T>
  T get(const char* what) {
    T v;
    take(&v, sizeof(T), what);
    return v;
  }
  void take(void* dst, std::size_t n, const char* what) {
    if (n > bytes_.size() - pos_) fail(std::string("truncated ") + what);
    std::memcpy(dst, bytes_.data() + pos_, n);
    pos_ += n;
  }
  [[noreturn]] void fail(const std::string& problem) const { throw FileError(std::string(source_) + ": " + problem); }

 private:
  std::span<const std::byte> bytes_;
  std::string_view source_;
  std::size_t pos_ = 0;
};

}  // namespace

std::vector<std::byte> encode_skin(const SkinBinding& skin) {
  const std::size_t v = skin.mesh.positions.size();
  if (skin.influence_offsets.size() != v + 1 || skin.influence_offsets.back() != skin.influences.size())
    throw InvalidParameter("encode_skin: influence offsets do not match the mesh");
  if (v > UINT32_MAX || skin.mesh.triangles.size() > UINT32_MAX || skin.influences.size() > UINT32_MAX)
    throw InvalidParameter("encode_skin: mesh too large for the .skin format");
  const bool normals = !skin.mesh.normals.empty(), uvs = !skin.mesh.uvs.empty();
  if ((normals && skin.mesh.normals.size() != v) || (uvs && skin.mesh.uvs.size() != v))
    throw InvalidParameter("encode_skin: normals or UVs do not match the vertex count");
  const bool corner_uvs = !skin.mesh.corner_uvs.empty();
  const std::size_t triangles = skin.mesh.triangles.size();
  if (corner_uvs && skin.mesh.corner_uvs.size() != 3 * triangles)  // every Mesh maker keeps them so
    throw std::logic_error("encode_skin: " + std::to_string(skin.mesh.corner_uvs.size()) + " corner UVs for " +
                           std::to_string(triangles) + " triangles");

  std::vector<std::byte> payload;
  payload.reserve(v * (12 + (normals ? 12 : 0) + (uvs ? 8 : 0) + 1) +
                  triangles * (12 + (corner_uvs ? kCornerUvBytes : 0)) + skin.influences.size() * kInfluenceBytes);
  Writer w(payload);
  w.put_bytes(skin.mesh.positions.data(), v * sizeof(glm::vec3));
  if (normals) w.put_bytes(skin.mesh.normals.data(), v * sizeof(glm::vec3));
  if (uvs) w.put_bytes(skin.mesh.uvs.data(), v * sizeof(glm::vec2));
  w.put_bytes(skin.mesh.triangles.data(), triangles * sizeof(glm::uvec3));
  if (corner_uvs) w.put_bytes(skin.mesh.corner_uvs.data(), triangles * kCornerUvBytes);
  for (std::size_t i = 0; i < v; ++i) {
    const std::uint32_t n = skin.influence_offsets[i + 1] - skin.influence_offsets[i];
    if (n < 1 || n > kMaxSkinInfluences)
      throw InvalidParameter("encode_skin: vertex " + std::to_string(i) + " has " + std::to_string(n) + " influences");
    w.put(static_cast<std::uint8_t>(n));
  }
  for (const SkinInfluence& in : skin.influences) {
    w.put(in.branch);
    w.put(in.u);
    w.put(in.offset.x);
    w.put(in.offset.y);
    w.put(in.offset.z);
    w.put(in.weight);
  }

  std::vector<std::byte> out;
  out.reserve(kHeaderBytes + payload.size());
  Writer h(out);
  h.put_bytes(kMagic.data(), kMagic.size());
  h.put(kSkinFileVersion);
  h.put(std::uint32_t((normals ? kFlagNormals : 0) | (uvs ? kFlagUvs : 0) | (corner_uvs ? kFlagCornerUvs : 0)));
  h.put(skin.tree_checksum);
  h.put(skin.branch_count);
  h.put(static_cast<std::uint32_t>(v));
  h.put(static_cast<std::uint32_t>(skin.mesh.triangles.size()));
  h.put(static_cast<std::uint32_t>(skin.influences.size()));
  h.put(std::uint32_t{0});
  h.put(static_cast<std::uint64_t>(payload.size()));
  h.put(crc32(payload));
  h.put(std::uint32_t{0});
  h.put_bytes(payload.data(), payload.size());
  return out;
}

SkinBinding decode_skin(std::span<const std::byte> bytes, std::string_view source) {
  Reader r(bytes, source);
  std::array<unsigned char, 8> magic{};
  if (bytes.size() < kHeaderBytes) r.fail("not a .skin file (too short for the header)");
  r.take(magic.data(), magic.size(), "magic");
  if (magic != kMagic) r.fail("not a .skin file (bad magic)");
  Header hd;
  hd.version = r.get<std::uint32_t>("version");
  if (hd.version != kSkinFileVersion)
    r.fail("version " + std::to_string(hd.version) + " is not supported (expected " + std::to_string(kSkinFileVersion) +
           ")");
  hd.flags = r.get<std::uint32_t>("flags");
  if (hd.flags & ~(kFlagNormals | kFlagUvs | kFlagCornerUvs)) r.fail("unknown flags " + std::to_string(hd.flags));
  hd.tree_checksum = r.get<std::uint32_t>("tree checksum");
  hd.branch_count = r.get<std::uint32_t>("branch count");
  hd.vertex_count = r.get<std::uint32_t>("vertex count");
  hd.triangle_count = r.get<std::uint32_t>("triangle count");
  hd.influence_count = r.get<std::uint32_t>("influence count");
  r.get<std::uint32_t>("reserved");
  hd.payload_bytes = r.get<std::uint64_t>("payload size");
  hd.payload_crc = r.get<std::uint32_t>("payload checksum");
  r.get<std::uint32_t>("reserved");

  if (hd.payload_bytes != bytes.size() - kHeaderBytes)
    r.fail("payload size " + std::to_string(hd.payload_bytes) + " does not match the file (" +
           std::to_string(bytes.size() - kHeaderBytes) + " bytes after the header)");
  const bool normals = hd.flags & kFlagNormals, uvs = hd.flags & kFlagUvs, corner_uvs = hd.flags & kFlagCornerUvs;
  // 64-bit arithmetic on 32-bit counts cannot overflow.
  const std::uint64_t v = hd.vertex_count;
  const std::uint64_t expected = v * (12 + (normals ? 12 : 0) + (uvs ? 8 : 0) + 1) +
                                 std::uint64_t{hd.triangle_count} * (12 + (corner_uvs ? kCornerUvBytes : 0)) +
                                 std::uint64_t{hd.influence_count} * kInfluenceBytes;
  if (expected != hd.payload_bytes)
    r.fail("counts (" + std::to_string(hd.vertex_count) + " vertices, " + std::to_string(hd.triangle_count) +
           " triangles, " + std::to_string(hd.influence_count) + " influences) do not match the payload size");
  if (hd.vertex_count == 0) r.fail("vertex count is 0");
  if (hd.branch_count == 0) r.fail("branch count is 0");
  const auto payload = bytes.subspan(kHeaderBytes);
  if (crc32(payload) != hd.payload_crc) r.fail("payload checksum mismatch (corrupt file)");

  SkinBinding skin;
  skin.tree_checksum = hd.tree_checksum;
  skin.branch_count = hd.branch_count;
  skin.mesh.positions.resize(v);
  r.take(skin.mesh.positions.data(), v * sizeof(glm::vec3), "positions");
  if (normals) {
    skin.mesh.normals.resize(v);
    r.take(skin.mesh.normals.data(), v * sizeof(glm::vec3), "normals");
  }
  if (uvs) {
    skin.mesh.uvs.resize(v);
    r.take(skin.mesh.uvs.data(), v * sizeof(glm::vec2), "uvs");
  }
  skin.mesh.triangles.resize(hd.triangle_count);
  r.take(skin.mesh.triangles.data(), skin.mesh.triangles.size() * sizeof(glm::uvec3), "triangles");
  if (corner_uvs) {
    skin.mesh.corner_uvs.resize(3 * std::size_t{hd.triangle_count});
    r.take(skin.mesh.corner_uvs.data(), std::size_t{hd.triangle_count} * kCornerUvBytes, "corner uvs");
  }
  for (std::size_t t = 0; t < skin.mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      if (skin.mesh.triangles[t][k] >= hd.vertex_count)
        r.fail("triangle " + std::to_string(t) + " indexes vertex " + std::to_string(skin.mesh.triangles[t][k]) +
               " of " + std::to_string(hd.vertex_count));
  for (std::size_t i = 0; i < v; ++i) {
    const glm::vec3 p = skin.mesh.positions[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      r.fail("vertex " + std::to_string(i) + " has a non-finite position");
  }

  skin.influence_offsets.resize(v + 1);
  skin.influence_offsets[0] = 0;
  for (std::size_t i = 0; i < v; ++i) {
    const auto n = r.get<std::uint8_t>("influence counts");
    if (n < 1 || n > kMaxSkinInfluences)
      r.fail("vertex " + std::to_string(i) + " has " + std::to_string(n) + " influences (1 to 4 allowed)");
    skin.influence_offsets[i + 1] = skin.influence_offsets[i] + n;
  }
  if (skin.influence_offsets.back() != hd.influence_count)
    r.fail("per-vertex influence counts sum to " + std::to_string(skin.influence_offsets.back()) + ", not " +
           std::to_string(hd.influence_count));
  skin.influences.resize(hd.influence_count);
  for (std::size_t k = 0; k < skin.influences.size(); ++k) {
    SkinInfluence& in = skin.influences[k];
    in.branch = r.get<std::uint32_t>("influences");
    in.u = r.get<float>("influences");
    in.offset.x = r.get<float>("influences");
    in.offset.y = r.get<float>("influences");
    in.offset.z = r.get<float>("influences");
    in.weight = r.get<float>("influences");
    if (in.branch >= hd.branch_count)
      r.fail("influence " + std::to_string(k) + " names branch " + std::to_string(in.branch) + " of " +
             std::to_string(hd.branch_count));
    if (!(in.u >= 0.0f && in.u <= 1.0f)) r.fail("influence " + std::to_string(k) + ": u is not in [0, 1]");
    if (!(in.weight >= 0.0f && in.weight <= 1.0f))
      r.fail("influence " + std::to_string(k) + ": weight is not in [0, 1]");
    if (!std::isfinite(in.offset.x) || !std::isfinite(in.offset.y) || !std::isfinite(in.offset.z))
      r.fail("influence " + std::to_string(k) + ": offset is not finite");
  }
  for (std::size_t i = 0; i < v; ++i) {
    float sum = 0.0f;
    for (std::uint32_t k = skin.influence_offsets[i]; k < skin.influence_offsets[i + 1]; ++k)
      sum += skin.influences[k].weight;
    if (std::abs(sum - 1.0f) > 1e-3f) r.fail("vertex " + std::to_string(i) + ": weights do not sum to 1");
  }
  return skin;
}

SkinBinding read_skin(const std::filesystem::path& path) {
  ReadFileOptions options;  // a foreign file is named before it is read whole
  options.magic = std::string_view(reinterpret_cast<const char*>(kMagic.data()), kMagic.size());
  options.magic_error = "not a .skin file (bad magic)";
  const auto bytes = read_file_bytes(path, options);
  return decode_skin(bytes, path.string());
}

void write_skin(const SkinBinding& skin, const std::filesystem::path& path) {
  write_file_atomically(path, encode_skin(skin));
}

}  // namespace treekit
