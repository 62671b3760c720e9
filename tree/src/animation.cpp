#include "treekit/tree/animation.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>

#include <tbb/parallel_for.h>
#include <zlib.h>
#include <glm/gtc/packing.hpp>

#include "treekit/tree/budget.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

static_assert(std::endian::native == std::endian::little, ".treeanim I/O assumes a little-endian host");

namespace treekit {
namespace {

constexpr std::array<unsigned char, 8> kMagic = {0x89, 'T', 'K', 'A', '\r', '\n', 0x1a, '\n'};
constexpr std::size_t kHeaderBytes = 56;
constexpr std::uint32_t kFlagHalf = 1u, kFlagNoAccumulate = 2u, kFlagQuantized = 4u;

constexpr float kHalfMax = 65504.0f;

template <class T>
void put(std::vector<std::byte>& out, T v) {
  const auto* p = reinterpret_cast<const std::byte*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

template <class T>
T get(std::span<const std::byte> bytes, std::size_t at) {
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof(T));
  return v;
}

std::uint16_t to_half(float v) { return glm::packHalf1x16(std::clamp(v, -kHalfMax, kHalfMax)); }

glm::vec3 through_half(glm::vec3 v) {
  return {glm::unpackHalf1x16(to_half(v.x)), glm::unpackHalf1x16(to_half(v.y)), glm::unpackHalf1x16(to_half(v.z))};
}

std::uint64_t zigzag(std::int64_t v) {
  return (static_cast<std::uint64_t>(v) << 1) ^ static_cast<std::uint64_t>(v >> 63);
}
std::int64_t unzigzag(std::uint64_t v) { return static_cast<std::int64_t>(v >> 1) ^ -static_cast<std::int64_t>(v & 1); }

void put_varint(std::vector<unsigned char>& out, std::uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<unsigned char>(v | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<unsigned char>(v));
}

// The whole number of steps a quantised component is.
std::int64_t steps_of(float value, float step) { return std::llround(double(value) / double(step)); }
float from_steps(std::int64_t k, float step) { return static_cast<float>(double(k) * double(step)); }

std::int64_t predicted(int order, std::int64_t k1, std::int64_t k2) {
  return order == 2 ? 2 * k1 - k2 : order == 1 ? k1 : 0;
}

// The steps of every component of every frame, frame-major.
std::vector<std::int64_t> whole_steps(const TreeAnimation& a) {
  const std::size_t per_frame = a.total_branches();
  std::vector<std::int64_t> k(a.bends.size() * 3);
  for (std::size_t i = 0; i < a.bends.size(); ++i)
    for (int c = 0; c < 3; ++c) k[3 * i + std::size_t(c)] = steps_of(a.bends[i][c], a.steps[i % per_frame]);
  return k;
}

// Per branch, the prediction order (0: none, 1: the last frame, 2: the line through the last
// two) whose residuals are smallest: a fluttering twig is best predicted by its last frame,
// a swaying limb by its last two.
std::vector<std::uint8_t> prediction_orders(const TreeAnimation& a, const std::vector<std::int64_t>& k) {
  const std::size_t per_frame = a.total_branches();
  std::vector<std::uint8_t> orders(per_frame, 0);
  for (std::size_t b = 0; b < per_frame; ++b) {
    double cost[3] = {0.0, 0.0, 0.0};
    for (std::uint32_t f = 0; f < a.frame_count; ++f)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (std::size_t(f) * per_frame + b) * 3 + std::size_t(c);
        const std::int64_t k1 = f >= 1 ? k[i - 3 * per_frame] : 0, k2 = f >= 2 ? k[i - 6 * per_frame] : 0;
        for (int order = 0; order < 3; ++order)
          cost[order] += std::log2(1.0 + std::abs(double(k[i] - predicted(std::min<int>(order, int(f)), k1, k2))));
      }
    orders[b] = static_cast<std::uint8_t>(std::min_element(cost, cost + 3) - cost);
  }
  return orders;
}

// Per frame, branch and component: k minus its prediction (of its branch's order, lowered
// for the first frames) from the frames before, zigzag varints.
std::vector<unsigned char> quantized_residuals(const TreeAnimation& a, const std::vector<std::int64_t>& k,
                                               const std::vector<std::uint8_t>& orders) {
  const std::size_t per_frame = a.total_branches();
  std::vector<unsigned char> out;
  out.reserve(k.size());
  for (std::uint32_t f = 0; f < a.frame_count; ++f)
    for (std::size_t b = 0; b < per_frame; ++b)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (std::size_t(f) * per_frame + b) * 3 + std::size_t(c);
        const std::int64_t k1 = f >= 1 ? k[i - 3 * per_frame] : 0, k2 = f >= 2 ? k[i - 6 * per_frame] : 0;
        put_varint(out, zigzag(k[i] - predicted(std::min<int>(orders[b], int(f)), k1, k2)));
      }
  return out;
}
}  // namespace

TreeSignature tree_signature(const Tree& tree) {
  std::uint32_t crc = 0;
  auto feed = [&](const auto& v) { crc = crc32(std::span(reinterpret_cast<const std::byte*>(&v), sizeof(v)), crc); };
  for (const Branch& b : tree.branches) {
    feed(b.id);
    feed(b.parent);
    feed(b.parent_u);
    feed(b.level);
    feed(static_cast<std::uint32_t>(b.cvs.size()));
    crc = crc32(std::as_bytes(std::span(b.cvs)), crc);
  }
  // Posed leaves are placed from these, in the frames of the rest branches.
  feed(static_cast<std::uint32_t>(tree.leaves.size()));
  for (const Leaf& leaf : tree.leaves) {
    feed(leaf.branch);
    feed(leaf.u);
    feed(leaf.orientation.w);
    feed(leaf.orientation.x);
    feed(leaf.orientation.y);
    feed(leaf.orientation.z);
    feed(leaf.scale);
  }
  return {static_cast<std::uint32_t>(tree.branches.size()), crc};
}

std::size_t TreeAnimation::total_branches() const {
  std::size_t n = 0;
  for (const TreeSignature& s : trees) n += s.branch_count;
  return n;
}

std::size_t TreeAnimation::tree_offset(std::size_t tree) const {
  std::size_t n = 0;
  for (std::size_t k = 0; k < tree && k < trees.size(); ++k) n += trees[k].branch_count;
  return n;
}

std::span<const glm::vec3> TreeAnimation::frame_bends(std::int32_t frame, std::size_t tree) const {
  const std::int64_t index = std::int64_t(frame) - first_frame;
  if (index < 0 || index >= std::int64_t(frame_count))
    throw InvalidParameter("frame " + std::to_string(frame) + " is not in the animation (frames " +
                           std::to_string(first_frame) + "-" +
                           std::to_string(std::int64_t(first_frame) + frame_count - 1) + ")");
  if (tree >= trees.size())
    throw InvalidParameter("tree " + std::to_string(tree) + " is not in the animation (" +
                           std::to_string(trees.size()) + " trees)");
  const std::size_t at = static_cast<std::size_t>(index) * total_branches() + tree_offset(tree);
  return std::span(bends).subspan(at, trees[tree].branch_count);
}

TreeAnimation bake_animation(std::span<const AnimatedTree> trees, const ForceField& field, const BakeOptions& options) {
  if (!(options.fps > 0.0) || !std::isfinite(options.fps))
    throw InvalidParameter("fps: must be positive (" + std::to_string(options.fps) + ")");
  if (options.last_frame >= kMaxAnimationFrameNumber)
    throw InvalidParameter("frames: last frame " + std::to_string(options.last_frame) +
                           ": frame numbers must be below " + std::to_string(kMaxAnimationFrameNumber));
  if (options.last_frame < options.first_frame)
    throw InvalidParameter("frames: last frame " + std::to_string(options.last_frame) + " before first " +
                           std::to_string(options.first_frame));
  TreeAnimation anim;
  anim.fps = options.fps;
  anim.first_frame = options.first_frame;
  anim.frame_count = static_cast<std::uint32_t>(std::int64_t(options.last_frame) - options.first_frame + 1);
  anim.half_floats = options.half_floats;
  anim.accumulate = options.pose.accumulate;
  for (const AnimatedTree& t : trees) anim.trees.push_back(t.signature);
  const std::size_t per_frame = anim.total_branches();
  // The bends, then the encoded file (payload and output buffer) beside them.
  check_memory_budget(
      double(per_frame) * double(anim.frame_count) * 12.0 * 3.0,
      "animate: " + std::to_string(anim.frame_count) + " frames x " + std::to_string(per_frame) + " branches");
  // In pieces: first touching 70 MB took 0.35 s on a loaded machine, too long to wait for
  // after Ctrl-C.
  const std::size_t total = per_frame * anim.frame_count;
  anim.bends.reserve(total);
  while (anim.bends.size() < total) {
    throw_if_cancelled(options.progress);
    anim.bends.resize(std::min(total, anim.bends.size() + (std::size_t{1} << 20)));
  }

  std::atomic<std::uint32_t> done{0};
  std::mutex report_mutex;
  report_progress(options.progress, "animate", 0.0);
  tbb::parallel_for(std::uint32_t{0}, anim.frame_count, [&](std::uint32_t fi) {
    throw_if_cancelled(options.progress);
    const double t = double(std::int64_t(anim.first_frame) + fi) / options.fps;
    std::size_t offset = std::size_t(fi) * per_frame;
    PosedFrame frame;
    for (const AnimatedTree& tree : trees) {
      const std::span<glm::vec3> out(anim.bends.data() + offset, tree.rig->branches.size());
      SampleOptions sample = tree.sample;
      sample.parallel = false;
      sample_bends(*tree.rig, field, t, out, sample);
      const std::vector<Collider> colliders = colliders_at(field, t, sample.placement);
      if (!colliders.empty()) {
        // The refined bends are what the cache stores, so posing from it needs no colliders.
        PoseOptions po = options.pose;
        po.colliders = colliders;
        po.collision = field.collision;
        po.bend = field.bend;
        po.parallel = false;
        pose_with_bends(*tree.rig, out, frame, po);
        std::copy(frame.bends.begin(), frame.bends.end(), out.begin());
        frame.cvs.clear();
      }
      if (anim.half_floats)
        for (glm::vec3& b : out) b = through_half(b);
      offset += out.size();
    }
    const std::uint32_t n = ++done;
    std::lock_guard lock(report_mutex);
    report_progress(options.progress, "animate", double(n) / double(anim.frame_count));
  });
  return anim;
}

namespace {

constexpr std::size_t kPayloadSizeAt = 40;  // then its CRC-32 at 48

// The header, its payload size and checksum left for seal_payload, and the tree table.
void put_header_and_trees(std::vector<std::byte>& out, const TreeAnimation& a, std::uint32_t version,
                          std::uint32_t flags) {
  for (unsigned char c : kMagic) out.push_back(std::byte{c});
  put(out, version);
  put(out, flags);
  put(out, a.fps);
  put(out, a.first_frame);
  put(out, a.frame_count);
  put(out, static_cast<std::uint32_t>(a.trees.size()));
  put(out, std::uint32_t{0});
  put(out, std::uint64_t{0});  // payload size
  put(out, std::uint32_t{0});  // payload checksum
  put(out, std::uint32_t{0});
  for (const TreeSignature& s : a.trees) {
    put(out, s.branch_count);
    put(out, s.checksum);
  }
}

// Fills in the payload's size and checksum.
void seal_payload(std::vector<std::byte>& out) {
  const auto payload = std::span<const std::byte>(out).subspan(kHeaderBytes);
  const auto size = static_cast<std::uint64_t>(payload.size());
  const std::uint32_t crc = crc32(payload);
  std::memcpy(out.data() + kPayloadSizeAt, &size, sizeof size);
  std::memcpy(out.data() + kPayloadSizeAt + sizeof size, &crc, sizeof crc);
}

std::vector<std::byte> encode_quantized(const TreeAnimation& a) {
  if (a.half_floats) throw InvalidParameter("animation: a quantised cache cannot also be half floats");
  if (a.steps.size() != a.total_branches())
    throw InvalidParameter("animation: " + std::to_string(a.steps.size()) + " quantisation steps for " +
                           std::to_string(a.total_branches()) + " branches");
  const std::vector<std::int64_t> k = whole_steps(a);
  const std::vector<std::uint8_t> orders = prediction_orders(a, k);
  const std::vector<unsigned char> raw = quantized_residuals(a, k, orders);
  uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<unsigned char> packed(packed_size);
  if (compress2(packed.data(), &packed_size, raw.data(), static_cast<uLong>(raw.size()), Z_BEST_COMPRESSION) != Z_OK)
    throw InvalidParameter("animation: the bend stream could not be deflated");
  packed.resize(packed_size);
  std::vector<std::byte> out;
  put_header_and_trees(out, a, kQuantizedAnimationFileVersion,
                       kFlagQuantized | (a.accumulate ? 0u : kFlagNoAccumulate));
  for (float step : a.steps) put(out, step);
  for (std::uint8_t order : orders) put(out, order);
  put(out, static_cast<std::uint64_t>(raw.size()));
  const auto* p = reinterpret_cast<const std::byte*>(packed.data());
  out.insert(out.end(), p, p + packed.size());
  seal_payload(out);
  return out;
}

}  // namespace

std::vector<std::byte> encode_animation(const TreeAnimation& a) {
  if (!a.steps.empty()) return encode_quantized(a);
  // One buffer of the final size, the payload size and checksum filled in last: 600 frames
  // of a 10,000-branch tree are 71 MB, and growing a separate payload four bytes at a time
  // and copying it behind the header took 1.7 s that could not be interrupted.
  const std::size_t payload_bytes = a.trees.size() * 8 + a.bends.size() * 3 * (a.half_floats ? 2 : 4);
  std::vector<std::byte> out;
  out.reserve(kHeaderBytes + payload_bytes);
  put_header_and_trees(out, a, kAnimationFileVersion,
                       (a.half_floats ? kFlagHalf : 0u) | (a.accumulate ? 0u : kFlagNoAccumulate));
  for (const glm::vec3& b : a.bends)
    for (int k = 0; k < 3; ++k) {
      if (a.half_floats)
        put(out, to_half(b[k]));
      else
        put(out, b[k]);
    }
  seal_payload(out);
  return out;
}

namespace {

// The quantised payload after the tree table at `at`: steps, the residual stream, bends.
template <class Fail>
void decode_quantized(TreeAnimation& a, std::span<const std::byte> payload, std::size_t at, std::uint64_t total,
                      const Fail& fail, const Progress* progress) {
  std::uint64_t step_bytes = 0;
  if (__builtin_mul_overflow(total, std::uint64_t{5}, &step_bytes) || at + step_bytes + 8 > payload.size())
    fail("steps: " + std::to_string(total) + " branches need more than the " + std::to_string(payload.size()) +
         " payload bytes");
  a.steps.resize(total);
  for (float& step : a.steps) {
    step = get<float>(payload, at);
    at += 4;
    if (!(step > 0.0f) || !std::isfinite(step)) fail("steps: not a positive number");
  }
  std::vector<std::uint8_t> orders(total);
  for (std::uint8_t& order : orders) {
    order = get<std::uint8_t>(payload, at++);
    if (order > 2) fail("prediction orders: " + std::to_string(order) + " is not 0, 1 or 2");
  }
  const auto raw_size = get<std::uint64_t>(payload, at);
  at += 8;
  // Every component takes one to ten bytes of the stream.
  std::uint64_t components = 0;
  if (__builtin_mul_overflow(total, 3 * std::uint64_t(a.frame_count), &components) || raw_size < components ||
      raw_size / 10 > components)
    fail("bends: a stream of " + std::to_string(raw_size) + " bytes cannot hold " + std::to_string(a.frame_count) +
         " frames of " + std::to_string(total) + " branches");
  check_memory_budget(double(raw_size) + double(components) * 4.0 + double(total) * 48.0,
                      "animation: " + std::to_string(components) + " bend components");
  std::vector<unsigned char> raw(raw_size);
  uLongf inflated = static_cast<uLongf>(raw_size);
  const auto* packed = reinterpret_cast<const Bytef*>(payload.data() + at);
  if (uncompress(raw.data(), &inflated, packed, static_cast<uLong>(payload.size() - at)) != Z_OK ||
      inflated != raw_size)
    fail("bends: the deflated stream is damaged or truncated");
  throw_if_cancelled(progress);
  a.bends.resize(total * a.frame_count);
  std::vector<std::int64_t> k1(total * 3, 0), k2(total * 3, 0);
  std::size_t r = 0;
  for (std::uint32_t f = 0; f < a.frame_count; ++f) {
    if ((f & 63) == 0) throw_if_cancelled(progress);
    for (std::size_t b = 0; b < total; ++b)
      for (int c = 0; c < 3; ++c) {
        std::uint64_t v = 0;
        for (int shift = 0;; shift += 7) {
          if (r >= raw.size() || shift > 63) fail("bends: a residual runs past the stream");
          const unsigned char byte = raw[r++];
          v |= std::uint64_t(byte & 0x7f) << shift;
          if (!(byte & 0x80)) break;
        }
        const std::size_t i = 3 * b + std::size_t(c);
        const std::int64_t k = predicted(std::min<int>(orders[b], int(f)), k1[i], k2[i]) + unzigzag(v);
        if (std::abs(double(k)) > 2.0 * kMaxBendSteps) fail("bends: a bend beyond its branch's range");
        a.bends[std::size_t(f) * total + b][c] = from_steps(k, a.steps[b]);
        k2[i] = k1[i];
        k1[i] = k;
      }
  }
  if (r != raw.size()) fail("bends: " + std::to_string(raw.size() - r) + " bytes left after the last frame");
}

}  // namespace

TreeAnimation decode_animation(std::span<const std::byte> bytes, std::string_view source, const Progress* progress) {
  const std::string src(source);
  auto fail = [&](const std::string& what) { throw FileError(src + ": " + what); };
  if (bytes.size() < kHeaderBytes) fail("truncated (" + std::to_string(bytes.size()) + " bytes, header needs 56)");
  if (std::memcmp(bytes.data(), kMagic.data(), kMagic.size()) != 0) fail("not a .treeanim file (bad magic)");
  const auto version = get<std::uint32_t>(bytes, 8);
  if (version == 1)
    fail(
        "version 1: written by an older build, whose tree checksum leaves out the leaves, so it cannot be "
        "checked against a tree; bake the cache again (this build reads version " +
        std::to_string(kAnimationFileVersion) + ")");
  if (version != kAnimationFileVersion && version != kQuantizedAnimationFileVersion)
    fail("version: " + std::to_string(version) + " not supported (this build reads " +
         std::to_string(kAnimationFileVersion) + " and " + std::to_string(kQuantizedAnimationFileVersion) + ")");
  const auto flags = get<std::uint32_t>(bytes, 12);
  if (flags & ~(kFlagHalf | kFlagNoAccumulate | kFlagQuantized)) fail("flags: unknown bits set");
  const bool quantized = (flags & kFlagQuantized) != 0;
  if (quantized != (version == kQuantizedAnimationFileVersion))
    fail("flags: version " + std::to_string(version) + (quantized ? " cannot be" : " must be") + " quantised");
  if (quantized && (flags & kFlagHalf)) fail("flags: quantised and half floats at once");
  TreeAnimation a;
  a.half_floats = (flags & kFlagHalf) != 0;
  a.accumulate = (flags & kFlagNoAccumulate) == 0;
  a.fps = get<double>(bytes, 16);
  a.first_frame = get<std::int32_t>(bytes, 24);
  a.frame_count = get<std::uint32_t>(bytes, 28);
  const auto tree_count = get<std::uint32_t>(bytes, 32);
  const auto payload_bytes = get<std::uint64_t>(bytes, 40);
  const auto crc = get<std::uint32_t>(bytes, 48);
  if (!(a.fps > 0.0) || !std::isfinite(a.fps)) fail("fps: not a positive number");
  if (a.frame_count == 0) fail("frame_count: 0 (an animation has at least one frame)");
  // Frame numbers are int32 everywhere downstream; the last one must leave room to count past it.
  if (std::int64_t(a.first_frame) + std::int64_t(a.frame_count) > std::int64_t(kMaxAnimationFrameNumber))
    fail("frames: " + std::to_string(a.first_frame) + " + " + std::to_string(a.frame_count) +
         " frames runs past the largest frame number " + std::to_string(kMaxAnimationFrameNumber));
  if (payload_bytes != bytes.size() - kHeaderBytes)
    fail("truncated or padded (payload " + std::to_string(bytes.size() - kHeaderBytes) + " bytes, header says " +
         std::to_string(payload_bytes) + ")");
  const auto payload = bytes.subspan(kHeaderBytes);
  if (crc32(payload) != crc) fail("checksum mismatch (corrupt file)");
  if (std::uint64_t(tree_count) * 8 > payload.size()) fail("tree table: truncated");
  std::uint64_t total = 0;
  for (std::uint32_t k = 0; k < tree_count; ++k) {
    TreeSignature s{get<std::uint32_t>(payload, std::size_t(k) * 8),
                    get<std::uint32_t>(payload, std::size_t(k) * 8 + 4)};
    total += s.branch_count;
    a.trees.push_back(s);
  }
  if (quantized) {
    decode_quantized(a, payload, std::size_t(tree_count) * 8, total, fail, progress);
    return a;
  }
  // total < 2^64 / 2^32 and frame_count < 2^32, but their product with the record size can
  // wrap: compute it with overflow checks so a forged header cannot pass the size test.
  const std::uint64_t component = a.half_floats ? 2 : 4;
  std::uint64_t bend_bytes = 0;
  if (__builtin_mul_overflow(total, 3 * component, &bend_bytes) ||
      __builtin_mul_overflow(bend_bytes, std::uint64_t(a.frame_count), &bend_bytes) || bend_bytes > payload.size())
    fail("size: " + std::to_string(total) + " branches x " + std::to_string(a.frame_count) +
         " frames is more than the " + std::to_string(payload.size()) + " payload bytes hold");
  const std::uint64_t expected = std::uint64_t(tree_count) * 8 + bend_bytes;
  if (expected != payload.size())
    fail("size: " + std::to_string(payload.size()) + " payload bytes, " + std::to_string(expected) + " expected for " +
         std::to_string(a.frame_count) + " frames");
  // In pieces, as bake_animation zeroes them: first touching 71 MB took 0.22 s.
  const std::size_t count = total * a.frame_count;
  a.bends.reserve(count);
  while (a.bends.size() < count) {
    throw_if_cancelled(progress);
    a.bends.resize(std::min(count, a.bends.size() + (std::size_t{1} << 20)));
  }
  std::size_t at = std::size_t(tree_count) * 8;
  for (glm::vec3& b : a.bends)
    for (int k = 0; k < 3; ++k) {
      if (a.half_floats) {
        b[k] = glm::unpackHalf1x16(get<std::uint16_t>(payload, at));
        at += 2;
      } else {
        b[k] = get<float>(payload, at);
        at += 4;
      }
      if (!std::isfinite(b[k])) fail("bends: not a finite number");
    }
  return a;
}

TreeAnimation read_animation(const std::filesystem::path& path, const Progress* progress) {
  ReadFileOptions options;  // a foreign file is named before it is read whole
  options.magic = std::string_view(reinterpret_cast<const char*>(kMagic.data()), kMagic.size());
  options.magic_error = "not a .treeanim file (bad magic)";
  options.progress = progress;
  return decode_animation(read_file_bytes(path, options), path.string(), progress);
}

void write_animation(const TreeAnimation& animation, const std::filesystem::path& path) {
  write_file_atomically(path, encode_animation(animation));
}

void check_animation_matches(const TreeAnimation& a, std::size_t k, const Tree& tree, std::string_view source) {
  const std::string prefix = std::string(source) + ": tree " + std::to_string(k) + ": ";
  if (k >= a.trees.size())
    throw FileError(std::string(source) + ": animates " + std::to_string(a.trees.size()) + " trees, tree " +
                    std::to_string(k) + " is not among them");
  const TreeSignature s = tree_signature(tree);
  if (a.trees[k].branch_count != s.branch_count)
    throw FileError(prefix + "branch count " + std::to_string(a.trees[k].branch_count) + " does not match the tree's " +
                    std::to_string(s.branch_count));
  if (a.trees[k].checksum != s.checksum)
    throw FileError(prefix + "tree checksum does not match (the cache was baked for a different tree)");
}

AnimationFootprint animation_footprint(const Tree& tree, bool half_floats, int ring_sides) {
  AnimationFootprint f;
  const double cvs = static_cast<double>(total_cvs(tree));
  f.cache_bytes = double(tree.branches.size()) * 3.0 * (half_floats ? 2.0 : 4.0);
  f.baked_cv_bytes = cvs * 16.0;
  f.baked_mesh_bytes = cvs * double(ring_sides) * 12.0;
  return f;
}

}  // namespace treekit
