#include "treekit/tree/tree_io.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include "json_fields.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_stats.h"
#include "treekit/tree/validate.h"

static_assert(std::endian::native == std::endian::little, ".tree I/O assumes a little-endian host");

namespace treekit {
namespace {

// nlohmann::json with float numbers: parsing goes straight to float (std::strtof), so the
// shortest decimal a writer printed for a float reads back to the same bits.
using Json = nlohmann::basic_json<std::map, std::vector, std::string, bool, std::int64_t, std::uint64_t, float>;

constexpr std::array<unsigned char, 8> kMagic = {0x89, 'T', 'K', 'T', '\r', '\n', 0x1a, '\n'};
constexpr std::size_t kHeaderBytes = 32;
constexpr std::size_t kSectionHeaderBytes = 16;
constexpr std::size_t kBranchRecordBytes = 24;
constexpr std::size_t kCv32Bytes = 16;
constexpr std::size_t kCv16Bytes = 8;
constexpr std::size_t kCv16HeaderBytes = 32;
constexpr std::size_t kLeafRecordBytes = 28;
constexpr std::size_t kLeaf16HeaderBytes = 8;
constexpr std::size_t kLeaf16RecordBytes = 16;
constexpr std::uint32_t kSectionCritical = 1u;  // a reader that does not know it must refuse the file
constexpr std::uint16_t kBranchContinuesParent = 1u;

constexpr std::uint32_t tag(const char (&s)[5]) {
  return std::uint32_t(std::uint8_t(s[0])) | std::uint32_t(std::uint8_t(s[1])) << 8 |
         std::uint32_t(std::uint8_t(s[2])) << 16 | std::uint32_t(std::uint8_t(s[3])) << 24;
}
constexpr std::uint32_t kMeta = tag("META"), kBranches = tag("BRCH"), kCv32 = tag("CV32"), kCv16 = tag("CV16"),
                        kLeaves = tag("LEAF"), kLeaves16 = tag("LF16"), kSummary = tag("SUMM");
// SUMM: compute_stats of the tree, so `info` need not decode it. 5 u64 (branches, CVs,
// leaves, binary and quantised bytes), 8 float32 (height, trunk base radius, bounds min and
// max), u32 level count, u32 reserved, then per level 3 u64 (branches, CVs, leaves) and a
// float64 (total length).
constexpr std::size_t kSummaryFixedBytes = 5 * 8 + 8 * 4 + 8, kSummaryLevelBytes = 32;

std::size_t level_count(const Tree& tree) {
  std::size_t levels = 0;
  for (const Branch& b : tree.branches) levels = std::max<std::size_t>(levels, b.level + 1u);
  return levels;
}

std::string tag_name(std::uint32_t t) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((t >> (8 * i)) & 0xFF);
    s[i] = (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

class ByteWriter {
 public:
  void reserve(std::size_t n) { out_.reserve(n); }
  template <class T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t at = out_.size();
    out_.resize(at + sizeof(T));
    std::memcpy(out_.data() + at, &v, sizeof(T));
  }
  void put_bytes(std::span<const std::byte> b) {
    const std::size_t at = out_.size();
    out_.resize(at + b.size());
    if (!b.empty()) std::memcpy(out_.data() + at, b.data(), b.size());
  }
  template <class T>
  void patch(std::size_t at, T v) {
    std::memcpy(out_.data() + at, &v, sizeof(T));
  }
  std::size_t size() const { return out_.size(); }
  std::vector<std::byte>& bytes() { return out_; }

 private:
  std::vector<std::byte> out_;
};

class ByteReader {
 public:
  ByteReader(std::span<const std::byte> b, std::string_view source, std::string what)
      : bytes_(b), source_(source), what_(std::move(what)) {}
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::span<const std::byte> take(std::size_t n) {
    need(n);
    auto s = bytes_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  std::size_t position() const { return pos_; }

 private:
  void need(std::size_t n) const {
    if (bytes_.size() - pos_ < n)
      throw FileError(std::string(source_) + ": " + what_ + ": truncated (needs " + std::to_string(n) +
                      " more bytes at offset " + std::to_string(pos_) + ", has " +
                      std::to_string(bytes_.size() - pos_) + ")");
  }
  std::span<const std::byte> bytes_;
  std::size_t pos_ = 0;
  std::string_view source_;
  std::string what_;
};

// ---- style <-> JSON ---------------------------------------------------------------------

std::string format_float(float v) {
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  (void)ec;
  std::string s(buf, end);
  return s;
}

void append_vec3(std::string& out, glm::vec3 v) {
  out += '[';
  out += format_float(v.x);
  out += ',';
  out += format_float(v.y);
  out += ',';
  out += format_float(v.z);
  out += ']';
}

std::string escape_json(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out;
}

std::string style_to_json(const TreeStyle& s) {
  std::string out = "{\"species\":\"" + escape_json(s.species) + "\",\"leaf_shape\":\"" +
                    leaf_shape_name(s.leaf_shape) + "\",\"leaf_aspect\":" + format_float(s.leaf_aspect) +
                    ",\"bark_color\":";
  append_vec3(out, s.bark_color);
  out += ",\"leaf_color\":";
  append_vec3(out, s.leaf_color);
  // Written only when set, so that files of trees without them keep their bytes.
  if (s.leaf_stalk != 0.0f) out += ",\"leaf_stalk\":" + format_float(s.leaf_stalk);
  if (s.smooth_levels != 255) out += ",\"smooth_levels\":" + std::to_string(s.smooth_levels);
  out += '}';
  return out;
}

using detail::json_fail;

float get_float(const Json& j, std::string_view source, const std::string& field) {
  if (!j.is_number()) json_fail(source, field, "expected a number");
  const float v = j.get<float>();
  if (!std::isfinite(v)) json_fail(source, field, "not a finite number");
  return v;
}

glm::vec3 get_vec3(const Json& j, std::string_view source, const std::string& field) {
  if (!j.is_array() || j.size() != 3) json_fail(source, field, "expected [x, y, z]");
  return {get_float(j[0], source, field + "[0]"), get_float(j[1], source, field + "[1]"),
          get_float(j[2], source, field + "[2]")};
}

TreeStyle style_from_json(const Json& j, std::string_view source, const std::string& field) {
  TreeStyle s;
  if (!j.is_object()) json_fail(source, field, "expected an object");
  if (auto it = j.find("species"); it != j.end()) {
    if (!it->is_string()) json_fail(source, field + ".species", "expected a string");
    s.species = it->get<std::string>();
  }
  if (auto it = j.find("leaf_shape"); it != j.end()) {
    const std::string name = it->is_string() ? it->get<std::string>() : "";
    if (name == "quad")
      s.leaf_shape = LeafShape::Quad;
    else if (name == "blade")
      s.leaf_shape = LeafShape::Blade;
    else if (name == "custom")
      s.leaf_shape = LeafShape::Custom;
    else
      json_fail(source, field + ".leaf_shape", "expected \"quad\", \"blade\" or \"custom\"");
  }
  if (auto it = j.find("leaf_aspect"); it != j.end()) {
    s.leaf_aspect = get_float(*it, source, field + ".leaf_aspect");
    if (s.leaf_aspect <= 0.0f) json_fail(source, field + ".leaf_aspect", "must be positive");
  }
  if (auto it = j.find("bark_color"); it != j.end()) s.bark_color = get_vec3(*it, source, field + ".bark_color");
  if (auto it = j.find("leaf_color"); it != j.end()) s.leaf_color = get_vec3(*it, source, field + ".leaf_color");
  if (auto it = j.find("leaf_stalk"); it != j.end()) {
    s.leaf_stalk = get_float(*it, source, field + ".leaf_stalk");
    if (std::abs(s.leaf_stalk) > 100.0f)
      json_fail(source, field + ".leaf_stalk", "must be within [-100, 100] leaf lengths");
  }
  if (auto it = j.find("smooth_levels"); it != j.end()) {
    if (!it->is_number_integer() || it->get<std::int64_t>() < 0 || it->get<std::int64_t>() > 255)
      json_fail(source, field + ".smooth_levels", "expected an integer in [0, 255]");
    s.smooth_levels = std::uint8_t(it->get<std::int64_t>());
  }
  return s;
}

Json parse_json(std::string_view text, std::string_view source, const char* what) {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    std::string msg = e.what();
    // "[json.exception.parse_error.101] parse error at line 3, column 5: ..." -> keep the tail.
    if (auto pos = msg.find("parse error"); pos != std::string::npos) msg = msg.substr(pos);
    // The message quotes what the parser last read: any bytes, up to a whole line.
    throw FileError(std::string(source) + ": " + what + ": " + printable(msg, 160));
  } catch (const nlohmann::json::exception& e) {
    // e.g. "number overflow parsing '1e999'": a number no float can hold.
    std::string msg = e.what();
    if (auto pos = msg.find("] "); pos != std::string::npos) msg = msg.substr(pos + 2);
    throw FileError(std::string(source) + ": " + what + ": " + printable(msg, 160));
  }
}

// Quantised files lose the exact attachment points; they are recomputed from the parent's
// curve, parents first, so every child starts exactly on its (dequantised) parent.
void reattach_children(Tree& tree) {
  const TreeTopology topo = build_topology(tree);
  for (std::uint32_t i : topo.order) {
    const std::int32_t p = topo.parent_index[i];
    if (p < 0) continue;
    Branch& b = tree.branches[i];
    const Branch& parent = tree.branches[p];
    if (parent.cvs.size() < 2 || b.cvs.empty()) continue;
    b.cvs.front().position = evaluate_position(make_curve(parent.cvs), b.parent_u);
  }
}

}  // namespace

TreeFileKind tree_file_kind(const std::filesystem::path& path) {
  const std::string name = path.filename().string();
  auto ends_with = [&](std::string_view suffix) {
    return name.size() >= suffix.size() &&
           std::equal(suffix.rbegin(), suffix.rend(), name.rbegin(),
                      [](char a, char b) { return a == std::tolower(static_cast<unsigned char>(b)); });
  };
  return ends_with(".json") ? TreeFileKind::Json : TreeFileKind::Binary;
}

// ---- binary -----------------------------------------------------------------------------

// 16-bit CVs: positions as fractions of the tree's bounding box, radii of the largest
// radius. Refuses a tree where two consecutive CVs of a branch fall on one 16-bit step
// (their segment would vanish on reading).
struct CvQuantiser {
  glm::vec3 box_min{std::numeric_limits<float>::max()};
  glm::vec3 extent{0.0f};
  float max_radius = 0.0f;

  explicit CvQuantiser(const Tree& tree) {
    glm::vec3 box_max(-std::numeric_limits<float>::max());
    for (const Branch& b : tree.branches)
      for (const ControlVertex& cv : b.cvs) {
        box_min = glm::min(box_min, cv.position);
        box_max = glm::max(box_max, cv.position);
        max_radius = std::max(max_radius, cv.radius);
      }
    extent = glm::max(box_max - box_min, glm::vec3(1e-30f));
  }
  static std::uint16_t q(float v, float lo, float ext) {
    return static_cast<std::uint16_t>(std::lround(std::clamp((v - lo) / ext, 0.0f, 1.0f) * 65535.0f));
  }
  // Calls `emit` with (x, y, z, radius) of every CV in storage order; throws InvalidParameter.
  template <class Emit>
  void for_each(const Tree& tree, Emit&& emit) const {
    for (const Branch& b : tree.branches) {
      std::array<std::uint16_t, 3> prev{};
      for (std::size_t i = 0; i < b.cvs.size(); ++i) {
        const ControlVertex& cv = b.cvs[i];
        const std::array<std::uint16_t, 3> p = {q(cv.position.x, box_min.x, extent.x),
                                                q(cv.position.y, box_min.y, extent.y),
                                                q(cv.position.z, box_min.z, extent.z)};
        if (i > 0 && p == prev)
          throw InvalidParameter("quantise: branch " + std::to_string(b.id) + ": cvs[" + std::to_string(i) +
                                 "] is closer to cvs[" + std::to_string(i - 1) +
                                 "] than the 16-bit step; write without quantisation");
        prev = p;
        emit(std::array<std::uint16_t, 4>{p[0], p[1], p[2],
                                          max_radius > 0.0f ? q(cv.radius, 0.0f, max_radius) : std::uint16_t{0}});
      }
    }
  }
};

std::vector<std::byte> encode_tree(const Tree& tree, const TreeWriteOptions& options) {
  // Everything is written straight into the file buffer; sizes and the checksum are
  // patched in at the end.
  ByteWriter w;
  w.reserve(kHeaderBytes + 5 * kSectionHeaderBytes + 256 + tree.branches.size() * kBranchRecordBytes +
            total_cvs(tree) * (options.quantize ? kCv16Bytes : kCv32Bytes) + kCv16HeaderBytes +
            tree.leaves.size() * kLeafRecordBytes + kLeaf16HeaderBytes);
  w.put_bytes(std::as_bytes(std::span(kMagic)));
  w.put<std::uint32_t>(kTreeFileVersion);
  w.put<std::uint32_t>(0);  // section count
  w.put<std::uint64_t>(0);  // payload bytes
  w.put<std::uint32_t>(0);  // CRC-32
  w.put<std::uint32_t>(0);
  std::uint32_t section_count = 0;
  std::size_t section_start = 0;
  auto begin_section = [&](std::uint32_t tag, std::uint32_t flags) {
    w.put<std::uint32_t>(tag);
    w.put<std::uint32_t>(flags);
    w.put<std::uint64_t>(0);
    section_start = w.size();
    ++section_count;
  };
  auto end_section = [&] { w.patch<std::uint64_t>(section_start - 8, w.size() - section_start); };

  {
    const std::string meta = style_to_json(tree.style);
    begin_section(kMeta, 0);
    w.put_bytes(std::as_bytes(std::span(meta.data(), meta.size())));
    end_section();
  }
  if (!options.quantize) {
    const TreeStats stats = compute_stats(tree);
    begin_section(kSummary, 0);
    for (std::size_t v : {stats.branches, stats.cvs, stats.leaves, stats.binary_bytes, stats.quantized_bytes})
      w.put<std::uint64_t>(v);
    for (float v : {stats.height, stats.trunk_base_radius, stats.bounds.min.x, stats.bounds.min.y, stats.bounds.min.z,
                    stats.bounds.max.x, stats.bounds.max.y, stats.bounds.max.z})
      w.put<float>(v);
    w.put<std::uint32_t>(static_cast<std::uint32_t>(stats.levels.size()));
    w.put<std::uint32_t>(0);
    for (const LevelStats& l : stats.levels) {
      w.put<std::uint64_t>(l.branches);
      w.put<std::uint64_t>(l.cvs);
      w.put<std::uint64_t>(l.leaves);
      w.put<double>(l.total_length);
    }
    end_section();
  }
  {
    begin_section(kBranches, kSectionCritical);
    for (const Branch& b : tree.branches) {
      w.put<std::uint32_t>(b.id);
      w.put<std::int32_t>(b.parent);
      w.put<float>(b.parent_u);
      w.put<std::uint32_t>(static_cast<std::uint32_t>(b.cvs.size()));
      w.put<std::uint8_t>(b.level);
      w.put<std::uint8_t>(b.lobes);
      w.put<std::uint16_t>(b.continues_parent ? kBranchContinuesParent : 0);
      w.put<float>(b.lobe_depth);
    }
    end_section();
  }
  if (!options.quantize) {
    begin_section(kCv32, kSectionCritical);
    for (const Branch& b : tree.branches) w.put_bytes(std::as_bytes(std::span<const ControlVertex>(b.cvs)));
    end_section();
  } else {
    const CvQuantiser quantiser(tree);
    begin_section(kCv16, kSectionCritical);
    w.put(quantiser.box_min.x);
    w.put(quantiser.box_min.y);
    w.put(quantiser.box_min.z);
    w.put(quantiser.extent.x);
    w.put(quantiser.extent.y);
    w.put(quantiser.extent.z);
    w.put(quantiser.max_radius);
    w.put<std::uint32_t>(0);
    quantiser.for_each(tree, [&](const std::array<std::uint16_t, 4>& cv) {
      for (std::uint16_t c : cv) w.put(c);
    });
    end_section();
  }
  if (!tree.leaves.empty() && !options.quantize) {
    begin_section(kLeaves, 0);
    for (const Leaf& l : tree.leaves) {
      w.put<std::uint32_t>(l.branch);
      w.put<float>(l.u);
      w.put<float>(l.orientation.w);
      w.put<float>(l.orientation.x);
      w.put<float>(l.orientation.y);
      w.put<float>(l.orientation.z);
      w.put<float>(l.scale);
    }
    end_section();
  } else if (!tree.leaves.empty()) {
    // 16 bytes a leaf: u and scale as 16-bit fractions, the orientation as four signed
    // 16-bit components (renormalised on reading; error below 1e-4 rad).
    float max_scale = 0.0f;
    for (const Leaf& l : tree.leaves) max_scale = std::max(max_scale, l.scale);
    begin_section(kLeaves16, 0);
    w.put<float>(max_scale);
    w.put<std::uint32_t>(0);
    auto snorm = [](float v) { return static_cast<std::int16_t>(std::lround(std::clamp(v, -1.0f, 1.0f) * 32767.0f)); };
    for (const Leaf& l : tree.leaves) {
      w.put<std::uint32_t>(l.branch);
      w.put<std::uint16_t>(static_cast<std::uint16_t>(std::lround(std::clamp(l.u, 0.0f, 1.0f) * 65535.0f)));
      w.put<std::uint16_t>(static_cast<std::uint16_t>(
          std::max(1L, std::lround(std::clamp(l.scale / max_scale, 0.0f, 1.0f) * 65535.0f))));
      w.put(snorm(l.orientation.w));
      w.put(snorm(l.orientation.x));
      w.put(snorm(l.orientation.y));
      w.put(snorm(l.orientation.z));
    }
    end_section();
  }

  const std::size_t payload = w.size() - kHeaderBytes;
  w.patch<std::uint32_t>(12, section_count);
  w.patch<std::uint64_t>(16, payload);
  w.patch<std::uint32_t>(24, crc32(std::span(w.bytes()).subspan(kHeaderBytes)));
  return std::move(w.bytes());
}

std::size_t encoded_tree_size(const Tree& tree, const TreeWriteOptions& options) {
  std::size_t bytes = kHeaderBytes;
  bytes += kSectionHeaderBytes + style_to_json(tree.style).size();
  bytes += kSectionHeaderBytes + tree.branches.size() * kBranchRecordBytes;
  if (options.quantize) {
    CvQuantiser(tree).for_each(tree, [](const std::array<std::uint16_t, 4>&) {});  // refuses what encode_tree refuses
    bytes += kSectionHeaderBytes + kCv16HeaderBytes + total_cvs(tree) * kCv16Bytes;
  } else {
    bytes += kSectionHeaderBytes + kSummaryFixedBytes + level_count(tree) * kSummaryLevelBytes;
    bytes += kSectionHeaderBytes + total_cvs(tree) * kCv32Bytes;
  }
  if (!tree.leaves.empty())
    bytes += kSectionHeaderBytes + (options.quantize ? kLeaf16HeaderBytes + tree.leaves.size() * kLeaf16RecordBytes
                                                     : tree.leaves.size() * kLeafRecordBytes);
  return bytes;
}

namespace {

// The payload of a .tree after the header's checks (magic, version, size, checksum, a
// section count that fits), and its section count; throws FileError naming what is wrong.
std::span<const std::byte> checked_payload(std::span<const std::byte> bytes, std::string_view source,
                                           std::uint32_t& section_count) {
  const std::string src(source);
  if (bytes.size() < kMagic.size() || std::memcmp(bytes.data(), kMagic.data(), kMagic.size()) != 0)
    throw FileError(src + ": header: not a treekit .tree file (wrong magic number)");
  ByteReader header(bytes, source, "header");
  header.take(kMagic.size());
  const auto version = header.get<std::uint32_t>();
  section_count = header.get<std::uint32_t>();
  const auto payload_size = header.get<std::uint64_t>();
  const auto checksum = header.get<std::uint32_t>();
  header.get<std::uint32_t>();
  if (version == 0 || version > kTreeFileVersion)
    throw FileError(src + ": header.version: " + std::to_string(version) + " is not a version this treekit reads (1.." +
                    std::to_string(kTreeFileVersion) + ")");
  if (payload_size != bytes.size() - kHeaderBytes)
    throw FileError(src + ": header.payload_size: says " + std::to_string(payload_size) + " bytes, the file has " +
                    std::to_string(bytes.size() - kHeaderBytes) +
                    (payload_size > bytes.size() - kHeaderBytes ? " (truncated)" : ""));
  const auto payload = bytes.subspan(kHeaderBytes);
  if (crc32(payload) != checksum) throw FileError(src + ": header.checksum: mismatch, the file is corrupt");
  // Each section takes at least its header, so a hostile count cannot ask for more.
  if (section_count > payload.size() / kSectionHeaderBytes)
    throw FileError(src + ": header.section_count: " + std::to_string(section_count) + " sections cannot fit in " +
                    std::to_string(payload.size()) + " bytes");
  return payload;
}

}  // namespace

Tree decode_tree(std::span<const std::byte> bytes, std::string_view source) {
  const std::string src(source);
  std::uint32_t section_count = 0;
  const auto payload = checked_payload(bytes, source, section_count);

  Tree tree;
  std::span<const std::byte> branch_data, cv_data, leaf_data, meta_data, summary_data;
  std::uint32_t cv_tag = 0, leaf_tag = 0;
  ByteReader r(payload, source, "sections");
  for (std::uint32_t s = 0; s < section_count; ++s) {
    const auto t = r.get<std::uint32_t>();
    const auto flags = r.get<std::uint32_t>();
    const auto size = r.get<std::uint64_t>();
    if (size > r.remaining())
      throw FileError(src + ": section " + tag_name(t) + ": size " + std::to_string(size) +
                      " runs past the end of the file");
    const auto data = r.take(static_cast<std::size_t>(size));
    auto once = [&](std::span<const std::byte>& slot) {
      if (slot.data() != nullptr) throw FileError(src + ": section " + tag_name(t) + ": appears twice");
      slot = data;
    };
    if (t == kMeta)
      once(meta_data);
    else if (t == kSummary)
      once(summary_data);  // what read_tree_summary reads; the tree itself is decoded
    else if (t == kBranches)
      once(branch_data);
    else if (t == kCv32 || t == kCv16) {
      if (cv_tag != 0) throw FileError(src + ": section " + tag_name(t) + ": a second CV section");
      cv_tag = t;
      cv_data = data;
    } else if (t == kLeaves || t == kLeaves16) {
      if (leaf_tag != 0) throw FileError(src + ": section " + tag_name(t) + ": a second leaf section");
      leaf_tag = t;
      leaf_data = data;
    } else if (flags & kSectionCritical)
      throw FileError(src + ": section " + tag_name(t) + ": required by the file but unknown to this treekit");
    // Other unknown sections are skipped: files from newer writers stay readable.
  }
  if (r.remaining() != 0)
    throw FileError(src + ": sections: " + std::to_string(r.remaining()) + " stray bytes after the last section");
  if (branch_data.data() == nullptr) throw FileError(src + ": section BRCH: missing");
  if (cv_tag == 0) throw FileError(src + ": section CV32: missing");

  if (meta_data.data() != nullptr) {
    const std::string_view text(reinterpret_cast<const char*>(meta_data.data()), meta_data.size());
    tree.style = style_from_json(parse_json(text, source, "section META"), source, "META");
  }

  if (branch_data.size() % kBranchRecordBytes != 0)
    throw FileError(src + ": section BRCH: size " + std::to_string(branch_data.size()) +
                    " is not a whole number of branches");
  const std::size_t branch_count = branch_data.size() / kBranchRecordBytes;
  tree.branches.resize(branch_count);
  std::vector<std::uint32_t> cv_counts(branch_count);
  std::uint64_t cv_total = 0;
  ByteReader br(branch_data, source, "section BRCH");
  for (std::size_t i = 0; i < branch_count; ++i) {
    Branch& b = tree.branches[i];
    b.id = br.get<std::uint32_t>();
    b.parent = br.get<std::int32_t>();
    b.parent_u = br.get<float>();
    cv_counts[i] = br.get<std::uint32_t>();
    b.level = br.get<std::uint8_t>();
    b.lobes = br.get<std::uint8_t>();
    const auto flags = br.get<std::uint16_t>();
    b.continues_parent = (flags & kBranchContinuesParent) != 0;
    b.lobe_depth = br.get<float>();
    cv_total += cv_counts[i];
  }
  // The CV counts must add up to exactly what the CV section holds, so a hostile count
  // is refused before anything is allocated for it.
  const std::size_t cv_header = cv_tag == kCv16 ? kCv16HeaderBytes : 0;
  const std::size_t cv_record = cv_tag == kCv16 ? kCv16Bytes : kCv32Bytes;
  if (cv_data.size() < cv_header || (cv_data.size() - cv_header) % cv_record != 0 ||
      (cv_data.size() - cv_header) / cv_record != cv_total)
    throw FileError(src + ": section " + tag_name(cv_tag) + ": holds " +
                    std::to_string(cv_data.size() >= cv_header ? (cv_data.size() - cv_header) / cv_record : 0) +
                    " CVs, the branches list " + std::to_string(cv_total));
  ByteReader cr(cv_data, source, "section " + tag_name(cv_tag));
  if (cv_tag == kCv32) {
    for (std::size_t i = 0; i < branch_count; ++i) {
      auto& cvs = tree.branches[i].cvs;
      cvs.resize(cv_counts[i]);
      const auto raw = cr.take(std::size_t{cv_counts[i]} * kCv32Bytes);
      std::memcpy(cvs.data(), raw.data(), raw.size());
    }
  } else {
    glm::vec3 lo, ext;
    lo.x = cr.get<float>();
    lo.y = cr.get<float>();
    lo.z = cr.get<float>();
    ext.x = cr.get<float>();
    ext.y = cr.get<float>();
    ext.z = cr.get<float>();
    const float max_radius = cr.get<float>();
    cr.get<std::uint32_t>();
    for (std::size_t i = 0; i < branch_count; ++i) {
      auto& cvs = tree.branches[i].cvs;
      cvs.resize(cv_counts[i]);
      for (ControlVertex& cv : cvs) {
        for (int a = 0; a < 3; ++a) cv.position[a] = lo[a] + ext[a] * (float(cr.get<std::uint16_t>()) / 65535.0f);
        cv.radius = max_radius * (float(cr.get<std::uint16_t>()) / 65535.0f);
      }
    }
  }

  if (leaf_tag == kLeaves) {
    if (leaf_data.size() % kLeafRecordBytes != 0)
      throw FileError(src + ": section LEAF: size " + std::to_string(leaf_data.size()) +
                      " is not a whole number of leaves");
    tree.leaves.resize(leaf_data.size() / kLeafRecordBytes);
    ByteReader lr(leaf_data, source, "section LEAF");
    for (Leaf& l : tree.leaves) {
      l.branch = lr.get<std::uint32_t>();
      l.u = lr.get<float>();
      l.orientation.w = lr.get<float>();
      l.orientation.x = lr.get<float>();
      l.orientation.y = lr.get<float>();
      l.orientation.z = lr.get<float>();
      l.scale = lr.get<float>();
    }
  } else if (leaf_tag == kLeaves16) {
    if (leaf_data.size() < kLeaf16HeaderBytes || (leaf_data.size() - kLeaf16HeaderBytes) % kLeaf16RecordBytes != 0)
      throw FileError(src + ": section LF16: size " + std::to_string(leaf_data.size()) +
                      " is not a whole number of leaves");
    ByteReader lr(leaf_data, source, "section LF16");
    const float max_scale = lr.get<float>();
    lr.get<std::uint32_t>();
    tree.leaves.resize((leaf_data.size() - kLeaf16HeaderBytes) / kLeaf16RecordBytes);
    for (Leaf& l : tree.leaves) {
      l.branch = lr.get<std::uint32_t>();
      l.u = float(lr.get<std::uint16_t>()) / 65535.0f;
      l.scale = max_scale * (float(lr.get<std::uint16_t>()) / 65535.0f);
      glm::vec4 q;
      for (int k = 0; k < 4; ++k) q[k] = float(lr.get<std::int16_t>()) / 32767.0f;
      const float len = glm::length(q);
      if (!(len > 0.5f)) throw FileError(src + ": section LF16: leaf orientation is not a rotation");
      q /= len;
      l.orientation = glm::quat(q[0], q[1], q[2], q[3]);
    }
  }
  if (cv_tag == kCv16) {
    try {
      reattach_children(tree);
    } catch (const InvalidTree& e) {
      throw InvalidTree(src + ": " + e.what());
    }
  }
  return tree;
}

// ---- JSON -------------------------------------------------------------------------------

std::string tree_to_json(const Tree& tree) {
  std::string out;
  out.reserve(64 + total_cvs(tree) * 40 + tree.branches.size() * 80 + tree.leaves.size() * 80);
  out += "{\"format\":\"treekit-tree\",\"version\":" + std::to_string(kTreeFileVersion) + ",\n";
  out += "\"style\":" + style_to_json(tree.style) + ",\n\"branches\":[";
  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    const Branch& b = tree.branches[i];
    out += i ? ",\n" : "\n";
    out += "{\"id\":" + std::to_string(b.id) + ",\"parent\":" + std::to_string(b.parent) +
           ",\"parent_u\":" + format_float(b.parent_u) + ",\"level\":" + std::to_string(b.level);
    if (b.continues_parent) out += ",\"continues_parent\":true";
    if (b.lobes != 0 || b.lobe_depth != 0.0f)
      out += ",\"lobes\":" + std::to_string(b.lobes) + ",\"lobe_depth\":" + format_float(b.lobe_depth);
    out += ",\"cvs\":[";
    for (std::size_t k = 0; k < b.cvs.size(); ++k) {
      const ControlVertex& cv = b.cvs[k];
      if (k) out += ',';
      out += '[' + format_float(cv.position.x) + ',' + format_float(cv.position.y) + ',' + format_float(cv.position.z) +
             ',' + format_float(cv.radius) + ']';
    }
    out += "]}";
  }
  out += "\n],\n\"leaves\":[";
  for (std::size_t i = 0; i < tree.leaves.size(); ++i) {
    const Leaf& l = tree.leaves[i];
    out += i ? ",\n" : "\n";
    out += "{\"branch\":" + std::to_string(l.branch) + ",\"u\":" + format_float(l.u) + ",\"orientation\":[" +
           format_float(l.orientation.w) + ',' + format_float(l.orientation.x) + ',' + format_float(l.orientation.y) +
           ',' + format_float(l.orientation.z) + "],\"scale\":" + format_float(l.scale) + '}';
  }
  out += tree.leaves.empty() ? "]}\n" : "\n]}\n";
  return out;
}

Tree tree_from_json(std::string_view text, std::string_view source) {
  const Json j = parse_json(text, source, "JSON");
  if (!j.is_object() || !j.contains("format") || !j["format"].is_string() ||
      j["format"].get<std::string>() != "treekit-tree")
    json_fail(source, "format", "not a treekit tree (expected \"format\": \"treekit-tree\")");
  const auto version = detail::json_integer<std::uint32_t>(j.value("version", Json()), source, "version", 1, 1'000'000);
  if (version > kTreeFileVersion)
    json_fail(source, "version",
              std::to_string(version) + " is newer than this treekit reads (" + std::to_string(kTreeFileVersion) + ")");
  Tree tree;
  if (auto it = j.find("style"); it != j.end()) tree.style = style_from_json(*it, source, "style");
  const auto bit = j.find("branches");
  if (bit == j.end() || !bit->is_array()) json_fail(source, "branches", "missing or not an array");
  tree.branches.reserve(bit->size());
  for (std::size_t i = 0; i < bit->size(); ++i) {
    const Json& jb = (*bit)[i];
    const std::string f = "branches[" + std::to_string(i) + "]";
    if (!jb.is_object()) json_fail(source, f, "expected an object");
    Branch b;
    auto req = [&](const char* key) -> const Json& {
      auto it = jb.find(key);
      if (it == jb.end()) json_fail(source, f + "." + key, "missing");
      return *it;
    };
    b.id = detail::json_integer<std::uint32_t>(req("id"), source, f + ".id", 0, UINT32_MAX);
    b.parent = detail::json_integer<std::int32_t>(jb.value("parent", Json(-1)), source, f + ".parent", -1, INT32_MAX);
    b.parent_u = jb.contains("parent_u") ? get_float(jb["parent_u"], source, f + ".parent_u") : 0.0f;
    b.level = detail::json_integer<std::uint8_t>(jb.value("level", Json(0)), source, f + ".level", 0, 255);
    if (auto it = jb.find("continues_parent"); it != jb.end()) {
      if (!it->is_boolean()) json_fail(source, f + ".continues_parent", "expected true or false");
      b.continues_parent = it->get<bool>();
    }
    if (auto it = jb.find("lobes"); it != jb.end())
      b.lobes = detail::json_integer<std::uint8_t>(*it, source, f + ".lobes", 0, 255);
    if (auto it = jb.find("lobe_depth"); it != jb.end()) b.lobe_depth = get_float(*it, source, f + ".lobe_depth");
    const Json& cvs = req("cvs");
    if (!cvs.is_array()) json_fail(source, f + ".cvs", "expected an array of [x, y, z, radius]");
    b.cvs.resize(cvs.size());
    for (std::size_t k = 0; k < cvs.size(); ++k) {
      const std::string fk = f + ".cvs[" + std::to_string(k) + "]";
      const Json& c = cvs[k];
      if (!c.is_array() || c.size() != 4) json_fail(source, fk, "expected [x, y, z, radius]");
      b.cvs[k].position = {get_float(c[0], source, fk + ".x"), get_float(c[1], source, fk + ".y"),
                           get_float(c[2], source, fk + ".z")};
      b.cvs[k].radius = get_float(c[3], source, fk + ".radius");
      if (b.cvs[k].radius < 0.0f) json_fail(source, fk + ".radius", "negative (" + format_float(b.cvs[k].radius) + ")");
    }
    tree.branches.push_back(std::move(b));
  }
  if (auto lit = j.find("leaves"); lit != j.end()) {
    if (!lit->is_array()) json_fail(source, "leaves", "expected an array");
    tree.leaves.reserve(lit->size());
    for (std::size_t i = 0; i < lit->size(); ++i) {
      const Json& jl = (*lit)[i];
      const std::string f = "leaves[" + std::to_string(i) + "]";
      if (!jl.is_object()) json_fail(source, f, "expected an object");
      Leaf l;
      if (!jl.contains("branch")) json_fail(source, f + ".branch", "missing");
      l.branch = detail::json_integer<std::uint32_t>(jl["branch"], source, f + ".branch", 0, UINT32_MAX);
      l.u = jl.contains("u") ? get_float(jl["u"], source, f + ".u") : 0.0f;
      if (auto it = jl.find("orientation"); it != jl.end()) {
        if (!it->is_array() || it->size() != 4) json_fail(source, f + ".orientation", "expected [w, x, y, z]");
        l.orientation = glm::quat(
            get_float((*it)[0], source, f + ".orientation[0]"), get_float((*it)[1], source, f + ".orientation[1]"),
            get_float((*it)[2], source, f + ".orientation[2]"), get_float((*it)[3], source, f + ".orientation[3]"));
      }
      if (auto it = jl.find("scale"); it != jl.end()) l.scale = get_float(*it, source, f + ".scale");
      tree.leaves.push_back(l);
    }
  }
  return tree;
}

// ---- files ------------------------------------------------------------------------------

Tree read_tree(const std::filesystem::path& path) {
  const std::string name = path.string();
  Tree tree;
  if (tree_file_kind(path) == TreeFileKind::Json) {
    tree = tree_from_json(read_file_text(path), name);
  } else {
    ReadFileOptions options;  // a foreign file is named before it is read whole
    options.magic = std::string_view(reinterpret_cast<const char*>(kMagic.data()), kMagic.size());
    options.magic_error = "header: not a treekit .tree file (wrong magic number)";
    tree = decode_tree(MappedFile(path, options).bytes(), name);
  }
  validate(tree, name);
  return tree;
}

std::optional<TreeSummary> read_tree_summary(const std::filesystem::path& path) {
  if (tree_file_kind(path) != TreeFileKind::Binary) return std::nullopt;
  const std::string name = path.string();
  ReadFileOptions options;
  options.magic = std::string_view(reinterpret_cast<const char*>(kMagic.data()), kMagic.size());
  options.magic_error = "header: not a treekit .tree file (wrong magic number)";
  const MappedFile file(path, options);
  std::uint32_t section_count = 0;
  const auto payload = checked_payload(file.bytes(), name, section_count);
  std::span<const std::byte> meta, summary, branches, cvs;
  ByteReader r(payload, name, "sections");
  for (std::uint32_t i = 0; i < section_count; ++i) {
    const auto t = r.get<std::uint32_t>();
    r.get<std::uint32_t>();
    const auto size = r.get<std::uint64_t>();
    if (size > r.remaining()) return std::nullopt;
    const auto data = r.take(static_cast<std::size_t>(size));
    if (t == kMeta && meta.empty()) meta = data;
    if (t == kSummary && summary.empty()) summary = data;
    if (t == kBranches && branches.empty()) branches = data;
    if (t == kCv32 && cvs.empty()) cvs = data;
  }
  if (summary.size() < kSummaryFixedBytes) return std::nullopt;
  // SUMM holds no figures per stem. A tree with one root has them all (the stem is the
  // tree); its root's id and first CV are read from BRCH and CV32. With several roots (a
  // clump) or anything unusual, the tree is decoded instead.
  if (branches.empty() || branches.size() % kBranchRecordBytes != 0) return std::nullopt;
  StemStats stem;
  std::size_t roots = 0;
  std::uint64_t root_first_cv = 0, root_cvs = 0, cv_total = 0;
  ByteReader brr(branches, name, "section BRCH");
  for (std::size_t i = 0; i < branches.size() / kBranchRecordBytes; ++i) {
    const auto id = brr.get<std::uint32_t>();
    const auto parent = brr.get<std::int32_t>();
    brr.get<float>();
    const auto count = brr.get<std::uint32_t>();
    brr.take(8);
    if (parent == kNoParent) {
      if (++roots > 1) return std::nullopt;
      stem.root = id;
      root_first_cv = cv_total;
      root_cvs = count;
    }
    cv_total += count;
  }
  if (roots != 1 || cvs.size() % kCv32Bytes != 0 || cv_total != cvs.size() / kCv32Bytes) return std::nullopt;
  if (root_cvs > 0) {
    ByteReader cr(cvs.subspan(static_cast<std::size_t>(root_first_cv * kCv32Bytes), kCv32Bytes), name, "section CV32");
    stem.base.x = cr.get<float>();
    stem.base.y = cr.get<float>();
    stem.base.z = cr.get<float>();
    stem.base_radius = cr.get<float>();
  }
  TreeSummary out;
  if (!meta.empty())
    out.style = style_from_json(
        parse_json(std::string_view(reinterpret_cast<const char*>(meta.data()), meta.size()), name, "section META"),
        name, "META");
  ByteReader sr(summary, name, "section SUMM");
  TreeStats& st = out.stats;
  st.branches = sr.get<std::uint64_t>();
  st.cvs = sr.get<std::uint64_t>();
  st.leaves = sr.get<std::uint64_t>();
  st.binary_bytes = sr.get<std::uint64_t>();
  st.quantized_bytes = sr.get<std::uint64_t>();
  st.height = sr.get<float>();
  st.trunk_base_radius = sr.get<float>();
  st.bounds.min.x = sr.get<float>();
  st.bounds.min.y = sr.get<float>();
  st.bounds.min.z = sr.get<float>();
  st.bounds.max.x = sr.get<float>();
  st.bounds.max.y = sr.get<float>();
  st.bounds.max.z = sr.get<float>();
  const auto levels = sr.get<std::uint32_t>();
  sr.get<std::uint32_t>();
  if (std::uint64_t{levels} * kSummaryLevelBytes != sr.remaining()) return std::nullopt;
  st.levels.resize(levels);
  for (LevelStats& l : st.levels) {
    l.branches = sr.get<std::uint64_t>();
    l.cvs = sr.get<std::uint64_t>();
    l.leaves = sr.get<std::uint64_t>();
    l.total_length = sr.get<double>();
  }
  // The one stem is the whole tree: compute_stats gives it these very figures.
  stem.branches = st.branches;
  stem.cvs = st.cvs;
  stem.leaves = st.leaves;
  stem.height = st.height;
  st.stems.push_back(stem);
  return out;
}

void write_tree(const Tree& tree, const std::filesystem::path& path, const TreeWriteOptions& options) {
  if (options.quantize && tree_file_kind(path) == TreeFileKind::Json)
    throw InvalidParameter(path.string() +
                           ": quantize: a .tree.json holds full floats; quantised CVs need a binary .tree");
  validate(tree, path.string());
  if (tree_file_kind(path) == TreeFileKind::Json) {
    write_file_atomically(path, tree_to_json(tree));
  } else {
    write_file_atomically(path, encode_tree(tree, options));
  }
}

}  // namespace treekit
