#include "treekit/tree/animation_quantize.h"

#include <cstring>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>

#include "test_trees.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;

// data/forces/breeze.json's wind: gusts and turbulence that make twigs flutter.
ForceField gusty_breeze() {
  return forces_from_json(R"({"seed": 1, "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0,
    "gust_strength": 0.4, "gust_length": 25.0, "gust_width": 40.0, "gust_time": 8.0, "turbulence": 0.25,
    "turbulence_length": 3.0, "turbulence_time": 1.5, "sway": 0.35, "damping_ratio": 0.15}})");
}

QuantizeOptions within(double max_error) {
  QuantizeOptions o;
  o.max_error = max_error;
  return o;
}

struct Baked {
  Tree tree = testing::make_test_tree(30, 4);
  PoseRig rig = make_pose_rig(tree);
  AnimatedTree animated{&rig, tree_signature(tree), {}};
  TreeAnimation animation;
  explicit Baked(int frames = 48) {
    BakeOptions o;
    o.last_frame = frames - 1;
    animation = bake_animation(std::span(&animated, 1), gusty_breeze(), o);
  }
};

// The largest CV distance between posing two sets of bends, over every frame.
double posing_distance(const Baked& b, const TreeAnimation& x, const TreeAnimation& y) {
  double worst = 0.0;
  PosedFrame fx, fy;
  for (std::uint32_t f = 0; f < x.frame_count; ++f) {
    pose_with_bends(b.rig, x.frame_bends(x.first_frame + std::int32_t(f), 0), fx);
    pose_with_bends(b.rig, y.frame_bends(y.first_frame + std::int32_t(f), 0), fy);
    for (std::size_t v = 0; v < fx.cvs.size(); ++v)
      worst = std::max(worst, double(glm::distance(fx.cvs[v].position, fy.cvs[v].position)));
  }
  return worst;
}

TEST(AnimationQuantize, EveryPosedCvOfEveryFrameStaysWithinTheMaxError) {
  for (const double max_error : {1e-3, 1e-2}) {
    const Baked b;
    TreeAnimation q = b.animation;
    const QuantizeReport report = quantize_animation(q, std::span(&b.animated, 1), within(max_error));
    const double measured = posing_distance(b, b.animation, q);
    EXPECT_LE(measured, max_error);
    EXPECT_NEAR(report.max_error, measured, 1e-9) << "the report is what posing gives";
    EXPECT_GT(measured, 0.05 * max_error) << "the steps use the error allowed";
    EXPECT_GT(report.mean_error, 0.0);
    EXPECT_LT(report.mean_error, report.max_error);
    ASSERT_EQ(q.steps.size(), b.rig.branches.size());
    EXPECT_EQ(report.widening.size(), b.rig.generation_offsets.size() - 1);
  }
}

TEST(AnimationQuantize, TheFileGivesTheQuantisedBendsBackBitForBit) {
  const Baked b;
  TreeAnimation q = b.animation;
  quantize_animation(q, std::span(&b.animated, 1), within(1e-3));
  const std::vector<std::byte> bytes = encode_animation(q);
  std::uint32_t version = 0;
  std::memcpy(&version, bytes.data() + 8, 4);
  EXPECT_EQ(version, kQuantizedAnimationFileVersion);
  const TreeAnimation back = decode_animation(bytes, "q.treeanim");
  EXPECT_EQ(back.bends, q.bends);
  EXPECT_EQ(back.steps, q.steps);
  EXPECT_EQ(back.trees, q.trees);
  EXPECT_EQ(back.frame_count, q.frame_count);
  EXPECT_EQ(encode_animation(back), bytes);
  // A float cache is still version 2, as before.
  std::memcpy(&version, encode_animation(b.animation).data() + 8, 4);
  EXPECT_EQ(version, kAnimationFileVersion);
}

TEST(AnimationQuantize, AGustyBreezeCacheIsSeveralTimesSmallerThanFloats) {
  const Baked b(96);
  TreeAnimation q = b.animation;
  quantize_animation(q, std::span(&b.animated, 1), within(1e-3));
  const double floats = double(encode_animation(b.animation).size());
  const double quantised = double(encode_animation(q).size());
  EXPECT_GT(floats / quantised, 3.0) << floats << " against " << quantised;
}

TEST(AnimationQuantize, TheSameWithOneAndTwoThreads) {
  const Baked b;
  TreeAnimation two = b.animation, one = b.animation;
  quantize_animation(two, std::span(&b.animated, 1), within(1e-3));
  {
    tbb::global_control single(tbb::global_control::max_allowed_parallelism, 1);
    quantize_animation(one, std::span(&b.animated, 1), within(1e-3));
  }
  EXPECT_EQ(encode_animation(one), encode_animation(two));
}

TEST(AnimationQuantize, RefusesWhatItCannotKeep) {
  const Baked b(4);
  for (const double bad : {0.0, -1e-3, std::nan(""), std::numeric_limits<double>::infinity()}) {
    TreeAnimation q = b.animation;
    EXPECT_THROW(quantize_animation(q, std::span(&b.animated, 1), within(bad)), InvalidParameter) << bad;
  }
  TreeAnimation half = b.animation;
  half.half_floats = true;
  EXPECT_THROW(quantize_animation(half, std::span(&b.animated, 1)), InvalidParameter);
  TreeAnimation q = b.animation;
  EXPECT_THROW(quantize_animation(q, {}), InvalidParameter);
}

// A damaged payload whose checksum was made to match: the decoder's own checks name it.
std::vector<std::byte> with_payload_checksum(std::vector<std::byte> bytes) {
  const auto payload = std::span<const std::byte>(bytes).subspan(56);
  const std::uint64_t size = payload.size();
  const std::uint32_t crc = crc32(payload);
  std::memcpy(bytes.data() + 40, &size, 8);
  std::memcpy(bytes.data() + 48, &crc, 4);
  return bytes;
}

std::string decode_error(const std::vector<std::byte>& bytes) {
  try {
    decode_animation(bytes, "q.treeanim");
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

TEST(AnimationQuantize, RefusesADamagedStreamNamingWhatIsWrong) {
  const Baked b(6);
  TreeAnimation q = b.animation;
  quantize_animation(q, std::span(&b.animated, 1), within(1e-3));
  const std::vector<std::byte> bytes = encode_animation(q);
  const std::size_t branches = b.rig.branches.size();
  const std::size_t orders_at = 56 + 8 + 4 * branches;
  std::vector<std::byte> order = bytes;
  order[orders_at] = std::byte{7};
  EXPECT_THAT(decode_error(with_payload_checksum(order)), HasSubstr("q.treeanim: prediction orders: 7"));
  std::vector<std::byte> truncated = bytes;
  truncated.resize(bytes.size() - 5);
  EXPECT_THAT(decode_error(with_payload_checksum(truncated)), HasSubstr("q.treeanim: bends: the deflated stream"));
  std::vector<std::byte> step = bytes;
  const float negative = -1.0f;
  std::memcpy(step.data() + 56 + 8, &negative, 4);
  EXPECT_THAT(decode_error(with_payload_checksum(step)), HasSubstr("q.treeanim: steps: not a positive number"));
  std::vector<std::byte> raw_size = bytes;
  const std::uint64_t huge = std::uint64_t{1} << 60;
  std::memcpy(raw_size.data() + orders_at + branches, &huge, 8);
  EXPECT_THAT(decode_error(with_payload_checksum(raw_size)), HasSubstr("q.treeanim: bends: a stream of"));
  std::vector<std::byte> half = bytes;
  half[12] |= std::byte{1};
  EXPECT_THAT(decode_error(half), HasSubstr("q.treeanim: flags: quantised and half floats"));
}

}  // namespace
}  // namespace treekit
