#include "treekit/tree/frame_pattern.h"

#include <gtest/gtest.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

TEST(FramePattern, NamesFramesZeroPaddedToTheWidth) {
  const FramePattern p = parse_frame_pattern("sway_%04d.ply");
  EXPECT_TRUE(p.has_field);
  EXPECT_EQ(p.name(7), "sway_0007.ply");
  EXPECT_EQ(p.name(123456), "sway_123456.ply");
  EXPECT_EQ(parse_frame_pattern("f%d.png").name(42), "f42.png");
  EXPECT_EQ(parse_frame_pattern("f%5d.png").name(42), "f00042.png");
  EXPECT_EQ(parse_frame_pattern("f%010d.png").name(42), "f0000000042.png");
  EXPECT_EQ(parse_frame_pattern("f%03d.png").name(-4), "f-004.png");
}

TEST(FramePattern, APercentSignIsWrittenAsTwo) {
  const FramePattern p = parse_frame_pattern("100%%_%02d.ply");
  EXPECT_EQ(p.name(3), "100%_03.ply");
  EXPECT_EQ(parse_frame_pattern("100%%.ply").name(3), "100%.ply");
  EXPECT_FALSE(parse_frame_pattern("100%%.ply").has_field);
}

TEST(FramePattern, MatchesExactlyTheNamesOfItsFrames) {
  const FramePattern p = parse_frame_pattern("s_%03d.ply");
  for (int f : {0, 7, 999, 1000, 123456}) EXPECT_TRUE(p.matches(p.name(f))) << f;
  EXPECT_FALSE(p.matches("s_07.ply"));  // fewer digits than the width
  EXPECT_FALSE(p.matches("s_.ply"));
  EXPECT_FALSE(p.matches("s_0a7.ply"));
  EXPECT_FALSE(p.matches("t_007.ply"));
  EXPECT_FALSE(p.matches("s_007.obj"));
  EXPECT_TRUE(parse_frame_pattern("one.ply").matches("one.ply"));
  EXPECT_FALSE(parse_frame_pattern("one.ply").matches("one0.ply"));
}

TEST(FramePattern, RefusesASecondFieldAndOtherConversions) {
  for (const char* bad : {"a_%d_%d.ply", "a_%s.ply", "a_%.ply", "a_%", "a_%4x.png", "a_%011d.png", "a_%123d.png"}) {
    try {
      parse_frame_pattern(bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const InvalidParameter& e) {
      EXPECT_EQ(std::string(e.what()), std::string(bad) + ": a name takes one frame field, %d or %04d");
    }
  }
}

TEST(FramePattern, ANameWithoutAFieldIsNumberedBeforeItsExtension) {
  EXPECT_EQ(numbered_frame_pattern("spin.png").name(3), "spin_0003.png");
  EXPECT_EQ(numbered_frame_pattern("spin").name(12), "spin_0012");
  EXPECT_EQ(numbered_frame_pattern("spin_%02d.png").name(3), "spin_03.png");
}

}  // namespace
}  // namespace treekit
