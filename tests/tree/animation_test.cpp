#include "treekit/tree/animation.h"

#include <atomic>
#include <cstring>
#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <unistd.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;

ForceField breeze_with_collider() {
  return forces_from_json(R"({"wind": {"direction": [1, 0, 0], "speed": 6},
    "colliders": [{"type": "sphere", "radius": 0.4,
                   "path": [{"time": 0, "position": [-2, 0.5, 3]}, {"time": 1, "position": [2, 0.5, 3]}]}]})");
}

TreeAnimation bake(const Tree& tree, const PoseRig& rig, const ForceField& field, int first, int last,
                   bool half = false) {
  const AnimatedTree animated{&rig, tree_signature(tree), {}};
  BakeOptions o;
  o.first_frame = first;
  o.last_frame = last;
  o.half_floats = half;
  return bake_animation(std::span(&animated, 1), field, o);
}

TEST(Animation, FramePosedAloneEqualsTheSameFrameOfARange) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  const ForceField field = breeze_with_collider();
  const TreeAnimation anim = bake(tree, rig, field, 0, 23);
  for (int frame : {0, 7, 12, 23}) {
    const PoseResult alone = pose(tree, field, double(frame) / 24.0);
    PosedFrame from_cache;
    pose_with_bends(rig, anim.frame_bends(frame, 0), from_cache);
    EXPECT_EQ(posed_tree(tree, rig, from_cache), alone.posed) << "frame " << frame;
  }
  // A sub-range starting elsewhere gives the same frames.
  const TreeAnimation part = bake(tree, rig, field, 10, 13);
  for (int frame = 10; frame <= 13; ++frame) {
    const auto a = anim.frame_bends(frame, 0), b = part.frame_bends(frame, 0);
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size_bytes()), 0) << frame;
  }
}

TEST(Animation, RoundTripsThroughTheFile) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  const TreeAnimation anim = bake(tree, rig, breeze_with_collider(), -3, 5);
  const TreeAnimation back = decode_animation(encode_animation(anim));
  EXPECT_EQ(back.first_frame, -3);
  EXPECT_EQ(back.frame_count, 9u);
  EXPECT_EQ(back.fps, 24.0);
  EXPECT_EQ(back.trees, anim.trees);
  EXPECT_EQ(back.bends, anim.bends);
  EXPECT_EQ(encode_animation(anim).size(), 56 + 8 + 9 * tree.branches.size() * 12);

  const TreeAnimation half = bake(tree, rig, breeze_with_collider(), 0, 4, true);
  const auto bytes = encode_animation(half);
  EXPECT_EQ(bytes.size(), 56 + 8 + 5 * tree.branches.size() * 6);
  const TreeAnimation half_back = decode_animation(bytes);
  EXPECT_EQ(half_back.bends, half.bends);  // the baked bends already went through half floats
  const TreeAnimation full = bake(tree, rig, breeze_with_collider(), 0, 4);
  for (std::size_t i = 0; i < full.bends.size(); ++i)
    EXPECT_LE(glm::length(full.bends[i] - half.bends[i]), 1e-3f * glm::length(full.bends[i]) + 1e-7f);
}

TEST(Animation, RefusesAnotherTree) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  const TreeAnimation anim = bake(tree, rig, breeze_with_collider(), 0, 2);
  EXPECT_NO_THROW(check_animation_matches(anim, 0, tree, "a.treeanim"));
  Tree moved = tree;
  moved.branches[4].cvs[2].position.x += 0.01f;
  try {
    check_animation_matches(anim, 0, moved, "a.treeanim");
    FAIL() << "accepted a different tree";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("a.treeanim: tree 0: tree checksum does not match"));
  }
  Tree fewer = tree;
  fewer.branches.pop_back();
  try {
    check_animation_matches(anim, 0, fewer, "a.treeanim");
    FAIL() << "accepted a tree with another branch count";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("branch count 25 does not match the tree's 24"));
  }
}

TEST(Animation, RefusesATreeWhoseLeavesDiffer) {
  // Posed leaves are placed from the rest tree's leaf records (branch, u, orientation,
  // scale): a cache baked for a tree is refused for the same branches with other leaves.
  const Tree tree = testing::make_test_tree();
  ASSERT_FALSE(tree.leaves.empty());
  const PoseRig rig = make_pose_rig(tree);
  const TreeAnimation anim = bake(tree, rig, breeze_with_collider(), 0, 2);
  auto expect_refused = [&](const Tree& other, const char* what) {
    try {
      check_animation_matches(anim, 0, other, "a.treeanim");
      ADD_FAILURE() << "accepted a tree whose leaves differ in " << what;
    } catch (const FileError& e) {
      EXPECT_THAT(e.what(), HasSubstr("a.treeanim: tree 0: tree checksum does not match")) << what;
    }
  };
  Tree turned = tree;
  turned.leaves[3].orientation =
      glm::normalize(turned.leaves[3].orientation * glm::angleAxis(0.2f, glm::vec3(0, 0, 1)));
  expect_refused(turned, "orientation");
  Tree slid = tree;
  slid.leaves[3].u += 0.05f;
  expect_refused(slid, "u");
  Tree grown = tree;
  grown.leaves[3].scale *= 1.5f;
  expect_refused(grown, "scale");
  Tree elsewhere = tree;
  elsewhere.leaves[3].branch = elsewhere.leaves[4].branch;
  expect_refused(elsewhere, "branch");
  Tree fewer = tree;
  fewer.leaves.pop_back();
  expect_refused(fewer, "count");
  EXPECT_NO_THROW(check_animation_matches(anim, 0, tree, "a.treeanim"));
}

TEST(Animation, RefusesAVersionOneCacheWithAClearMessage) {
  // Version 1 tied a cache to its tree without the leaves: such a cache must be baked again.
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  auto bytes = encode_animation(bake(tree, rig, breeze_with_collider(), 0, 1));
  const std::uint32_t one = 1;
  std::memcpy(bytes.data() + 8, &one, sizeof one);
  try {
    decode_animation(bytes, "old.treeanim");
    FAIL() << "accepted a version 1 cache";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("old.treeanim: version 1"));
    EXPECT_THAT(e.what(), HasSubstr("leaves"));
    EXPECT_THAT(e.what(), HasSubstr("bake"));
  }
}

TEST(Animation, RefusesCorruptFiles) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  auto bytes = encode_animation(bake(tree, rig, breeze_with_collider(), 0, 2));
  auto flipped = bytes;
  flipped[100] ^= std::byte{0x10};
  EXPECT_THROW(decode_animation(flipped, "x.treeanim"), FileError);
  auto truncated = bytes;
  truncated.resize(bytes.size() - 6);
  EXPECT_THROW(decode_animation(truncated, "x.treeanim"), FileError);
  auto foreign = bytes;
  foreign[3] = std::byte{'X'};
  try {
    decode_animation(foreign, "x.treeanim");
    FAIL();
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("x.treeanim: not a .treeanim file"));
  }
}

TEST(Animation, IdenticalWithOneAndTwoThreads) {
  const Tree tree = testing::make_test_tree(30, 3);
  const PoseRig rig = make_pose_rig(tree);
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    return bake(tree, rig, breeze_with_collider(), 0, 11);
  };
  const TreeAnimation one = run(1), two = run(2);
  ASSERT_EQ(one.bends.size(), two.bends.size());
  EXPECT_EQ(std::memcmp(one.bends.data(), two.bends.data(), one.bends.size() * sizeof(glm::vec3)), 0);
}

TEST(Animation, StopsWhenCancelled) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  std::atomic<bool> cancel{true};
  Progress progress;
  progress.cancel = &cancel;
  const AnimatedTree animated{&rig, tree_signature(tree), {}};
  BakeOptions o;
  o.last_frame = 100;
  o.progress = &progress;
  EXPECT_THROW(bake_animation(std::span(&animated, 1), breeze_with_collider(), o), Cancelled);
}

// Regression: reading a 600-frame cache of black tupelo (71 MB) took 0.6-0.8 s that Ctrl-C
// could not interrupt, so deform was ended by the watchdog instead.
TEST(Animation, ReadingStopsWhenCancelled) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  const TreeAnimation anim = bake(tree, rig, breeze_with_collider(), 0, 5);
  const auto path =
      std::filesystem::temp_directory_path() / ("treekit_anim_cancel_" + std::to_string(::getpid()) + ".treeanim");
  write_animation(anim, path);
  std::atomic<bool> stop{true};
  Progress progress;
  progress.cancel = &stop;
  EXPECT_THROW(read_animation(path, &progress), Cancelled);
  EXPECT_THROW(decode_animation(encode_animation(anim), "<memory>", &progress), Cancelled);
  stop = false;
  EXPECT_EQ(read_animation(path, &progress).bends, anim.bends);
  std::filesystem::remove(path);
}

TEST(Animation, FootprintIsFarBelowBakedGeometry) {
  const Tree tree = testing::make_test_tree();
  const AnimationFootprint f = animation_footprint(tree, true);
  EXPECT_EQ(f.cache_bytes, double(tree.branches.size()) * 6.0);
  EXPECT_EQ(f.baked_cv_bytes, double(total_cvs(tree)) * 16.0);
  EXPECT_LT(f.cache_bytes * 5.0, f.baked_cv_bytes);
}

}  // namespace
}  // namespace treekit
