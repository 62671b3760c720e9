#include "treekit/skin/skin_io.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "skin_fixtures.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

SkinBinding test_skin() {
  const Tree tree = testing::skin_test_tree();
  return bind_skin(testing::skin_test_tubes(tree), tree).skin;
}

bool same(const SkinBinding& a, const SkinBinding& b) {
  if (!(a.mesh == b.mesh) || a.influence_offsets != b.influence_offsets || a.tree_checksum != b.tree_checksum ||
      a.branch_count != b.branch_count || a.influences.size() != b.influences.size())
    return false;
  for (std::size_t k = 0; k < a.influences.size(); ++k) {
    const SkinInfluence &x = a.influences[k], &y = b.influences[k];
    if (x.branch != y.branch || x.u != y.u || x.offset != y.offset || x.weight != y.weight) return false;
  }
  return true;
}

void put_u32(std::vector<std::byte>& bytes, std::size_t at, std::uint32_t v) { std::memcpy(bytes.data() + at, &v, 4); }

TEST(SkinIo, RoundTripIsExact) {
  const SkinBinding skin = test_skin();
  const auto bytes = encode_skin(skin);
  EXPECT_TRUE(same(decode_skin(bytes), skin));
  EXPECT_EQ(encode_skin(decode_skin(bytes)), bytes);
}

TEST(SkinIo, FileRoundTripLeavesNoTemporaryBehind) {
  const SkinBinding skin = test_skin();
  const auto dir = std::filesystem::temp_directory_path() / "treekit_skin_io_test";
  std::filesystem::create_directories(dir);
  const auto path = dir / "t.skin";
  write_skin(skin, path);
  EXPECT_TRUE(same(read_skin(path), skin));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  std::filesystem::remove_all(dir);
}

TEST(SkinIo, CorruptForeignAndTruncatedFilesAreRefused) {
  const auto bytes = encode_skin(test_skin());
  auto flipped = bytes;
  flipped[flipped.size() / 2] ^= std::byte{0x40};
  EXPECT_THROW(decode_skin(flipped, "x.skin"), FileError);
  auto foreign = bytes;
  foreign[1] = std::byte{'X'};
  EXPECT_THROW(decode_skin(foreign, "x.skin"), FileError);
  EXPECT_THROW(decode_skin(std::span(bytes).first(bytes.size() - 5), "x.skin"), FileError);
  EXPECT_THROW(decode_skin(std::span(bytes).first(20), "x.skin"), FileError);
  auto future = bytes;
  put_u32(future, 8, 99);
  try {
    decode_skin(future, "x.skin");
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("version 99"), std::string::npos) << e.what();
  }
}

TEST(SkinIo, HostileCountsAreRefusedBeforeAllocating) {
  const auto bytes = encode_skin(test_skin());
  for (std::size_t field : {24u, 28u, 32u}) {  // vertex, triangle, influence counts
    auto hostile = bytes;
    put_u32(hostile, field, 0xFFFFFFF0u);
    try {
      decode_skin(hostile, "x.skin");
      FAIL() << "field at " << field;
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find("do not match the payload size"), std::string::npos) << e.what();
    }
  }
}

TEST(SkinIo, AnInfluenceNamingAMissingBranchIsRefused) {
  SkinBinding skin = test_skin();
  skin.influences[3].branch = skin.branch_count + 2;
  EXPECT_THROW(decode_skin(encode_skin(skin), "x.skin"), FileError);
}

// A bound hero keeps its bark charts: corner UVs are flag 4, three UVs a triangle after the
// triangles; a binding without them is laid out as before (flags 1 | 2 for a tube mesh).
TEST(SkinIo, CornerUvsRoundTripAndAFileWithoutThemIsAsBefore) {
  const SkinBinding plain = test_skin();
  const auto plain_bytes = encode_skin(plain);
  const auto flags = [](const std::vector<std::byte>& bytes) {
    std::uint32_t f = 0;
    std::memcpy(&f, bytes.data() + 12, 4);
    return f;
  };
  EXPECT_EQ(flags(plain_bytes), 3u);
  SkinBinding hero = plain;
  hero.mesh.uvs.clear();
  hero.mesh.corner_uvs.resize(3 * hero.mesh.triangles.size());
  for (std::size_t c = 0; c < hero.mesh.corner_uvs.size(); ++c)
    hero.mesh.corner_uvs[c] = glm::vec2(float(c % 7) * 0.125f, float(c / 3) * 1e-3f);
  const auto bytes = encode_skin(hero);
  EXPECT_EQ(flags(bytes), 1u | 4u);
  EXPECT_EQ(bytes.size(), plain_bytes.size() - 8 * hero.mesh.positions.size() + 24 * hero.mesh.triangles.size());
  EXPECT_TRUE(same(decode_skin(bytes), hero));
  EXPECT_EQ(encode_skin(decode_skin(bytes)), bytes);
  // The payload size must agree with the flag either way.
  auto unflagged = bytes;
  put_u32(unflagged, 12, 1u);
  EXPECT_THROW(decode_skin(unflagged, "x.skin"), FileError);
  auto claimed = plain_bytes;
  put_u32(claimed, 12, 3u | 4u);
  EXPECT_THROW(decode_skin(claimed, "x.skin"), FileError);
  hero.mesh.corner_uvs.pop_back();
  EXPECT_THROW(encode_skin(hero), std::logic_error);
}

}  // namespace
}  // namespace treekit
