#include "treekit/tree/tree_io.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_trees.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/validate.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr std::size_t kHeader = 32;

// Rewrites the header checksum after a deliberate edit, so the reader gets past the CRC
// and must catch the edit itself.
void fix_checksum(std::vector<std::byte>& bytes) {
  const std::uint32_t crc = crc32(std::span(bytes).subspan(kHeader));
  std::memcpy(bytes.data() + 24, &crc, 4);
}

// Offset of the data of the first section with this tag.
std::size_t section_data(const std::vector<std::byte>& bytes, const char* tag) {
  std::size_t pos = kHeader;
  while (pos + 16 <= bytes.size()) {
    std::uint64_t size;
    std::memcpy(&size, bytes.data() + pos + 8, 8);
    if (std::memcmp(bytes.data() + pos, tag, 4) == 0) return pos + 16;
    pos += 16 + size;
  }
  return 0;
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_io_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST(TreeIo, BinaryRoundTripIsExact) {
  const Tree tree = testing::make_test_tree();
  const Tree back = decode_tree(encode_tree(tree));
  EXPECT_EQ(back, tree);
}

TEST(TreeIo, JsonRoundTripKeepsEveryFloatBit) {
  Tree tree = testing::make_test_tree();
  // Values with no short decimal form.
  tree.branches[0].cvs[1].position.x = std::nextafter(0.1f, 1.0f);
  tree.branches[0].cvs[2].radius = 1.0f / 3.0f;
  tree.branches[0].cvs[3].position.y = 1.0e-38f;  // subnormal-adjacent
  const Tree back = tree_from_json(tree_to_json(tree));
  EXPECT_EQ(back, tree);
}

TEST(TreeIo, BinaryToJsonToBinaryGivesTheSameBytes) {
  const Tree tree = testing::make_test_tree();
  const auto bytes = encode_tree(tree);
  const auto again = encode_tree(tree_from_json(tree_to_json(decode_tree(bytes))));
  EXPECT_EQ(bytes, again);
}

TEST(TreeIo, DefaultLayoutIs16BytesPerCvAnd24PerBranch) {
  Tree tree = testing::make_test_tree();
  tree.leaves.clear();
  const auto bytes = encode_tree(tree);
  const std::size_t meta = [&] {
    std::uint64_t size;
    std::memcpy(&size, bytes.data() + section_data(bytes, "META") - 8, 8);
    return static_cast<std::size_t>(size) + 16;
  }();
  const std::size_t summary = [&] {
    std::uint64_t size;
    std::memcpy(&size, bytes.data() + section_data(bytes, "SUMM") - 8, 8);
    return static_cast<std::size_t>(size) + 16;
  }();
  // SUMM: 80 bytes, then 32 a level.
  std::size_t levels = 0;
  for (const Branch& b : tree.branches) levels = std::max<std::size_t>(levels, b.level + 1u);
  EXPECT_EQ(summary, 16 + 80 + 32 * levels);
  const std::size_t fixed = kHeader + meta + summary + 2 * 16;  // header, META, SUMM, two section headers
  EXPECT_EQ(bytes.size(), fixed + 16 * total_cvs(tree) + 24 * tree.branches.size());
}

TEST(TreeIo, QuantisedFileIsSmallerAndStaysValid) {
  const Tree tree = testing::make_test_tree();
  const auto full = encode_tree(tree);
  const auto small = encode_tree(tree, TreeWriteOptions{.quantize = true});
  EXPECT_LT(small.size(), full.size() - 7 * total_cvs(tree));
  const Tree back = decode_tree(small);
  EXPECT_NO_THROW(validate(back)) << "children must be re-attached exactly";
  const TreeBounds box = bounds(tree);
  const float step = glm::length(box.max - box.min) / 65535.0f;
  for (std::size_t b = 0; b < tree.branches.size(); ++b)
    for (std::size_t i = 1; i < tree.branches[b].cvs.size(); ++i)
      EXPECT_LT(glm::length(back.branches[b].cvs[i].position - tree.branches[b].cvs[i].position), 2 * step);
  ASSERT_EQ(back.leaves.size(), tree.leaves.size());
  for (std::size_t i = 0; i < tree.leaves.size(); ++i) {
    EXPECT_EQ(back.leaves[i].branch, tree.leaves[i].branch);
    EXPECT_NEAR(back.leaves[i].u, tree.leaves[i].u, 1.0f / 65535.0f);
    EXPECT_NEAR(back.leaves[i].scale, tree.leaves[i].scale, 1e-4f * tree.leaves[i].scale + 1e-6f);
    const float dot = std::abs(glm::dot(back.leaves[i].orientation, tree.leaves[i].orientation));
    EXPECT_GT(dot, 0.9999995f) << "orientation off by more than 0.1 degree";
  }
}

TEST(TreeIo, RefusesForeignFiles) {
  const std::string png = "\x89PNG\r\n\x1a\n and some more bytes to fill a header";
  const auto bytes = std::as_bytes(std::span(png.data(), png.size()));
  EXPECT_THAT([&] { decode_tree(bytes, "x.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("x.tree: header: not a treekit .tree file")));
}

TEST(TreeIo, EveryTruncationIsAnErrorNotACrash) {
  const auto bytes = encode_tree(testing::make_test_tree(2, 1));
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    const std::span<const std::byte> cut(bytes.data(), n);
    EXPECT_THROW(decode_tree(cut, "cut.tree"), FileError) << "length " << n;
  }
}

TEST(TreeIo, DetectsCorruptionByChecksum) {
  auto bytes = encode_tree(testing::make_test_tree());
  bytes[bytes.size() / 2] ^= std::byte{0x10};
  EXPECT_THAT([&] { decode_tree(bytes, "c.tree"); }, ::testing::ThrowsMessage<FileError>(HasSubstr("checksum")));
}

TEST(TreeIo, HostileCvCountIsRefusedWithoutAllocating) {
  auto bytes = encode_tree(testing::make_test_tree());
  const std::size_t brch = section_data(bytes, "BRCH");
  const std::uint32_t huge = 0xFFFFFFF0u;
  std::memcpy(bytes.data() + brch + 12, &huge, 4);  // cv count of branch 0
  fix_checksum(bytes);
  EXPECT_THAT([&] { decode_tree(bytes, "h.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("CVs, the branches list")));
}

TEST(TreeIo, HostileSectionCountIsRefused) {
  auto bytes = encode_tree(testing::make_test_tree());
  const std::uint32_t huge = 0x7FFFFFFFu;
  std::memcpy(bytes.data() + 12, &huge, 4);
  EXPECT_THAT([&] { decode_tree(bytes, "h.tree"); }, ::testing::ThrowsMessage<FileError>(HasSubstr("section_count")));
}

TEST(TreeIo, NewerVersionIsRefused) {
  auto bytes = encode_tree(testing::make_test_tree());
  const std::uint32_t v = kTreeFileVersion + 1;
  std::memcpy(bytes.data() + 8, &v, 4);
  EXPECT_THAT([&] { decode_tree(bytes, "v.tree"); }, ::testing::ThrowsMessage<FileError>(HasSubstr("header.version")));
}

// Appends a section to a valid file (and fixes its header), as a newer writer would.
std::vector<std::byte> with_extra_section(std::vector<std::byte> bytes, const char* tag, std::uint32_t flags) {
  const std::string data = "future data";
  std::vector<std::byte> section(16 + data.size());
  std::memcpy(section.data(), tag, 4);
  std::memcpy(section.data() + 4, &flags, 4);
  const std::uint64_t size = data.size();
  std::memcpy(section.data() + 8, &size, 8);
  std::memcpy(section.data() + 16, data.data(), data.size());
  bytes.insert(bytes.end(), section.begin(), section.end());
  std::uint32_t count;
  std::memcpy(&count, bytes.data() + 12, 4);
  ++count;
  std::memcpy(bytes.data() + 12, &count, 4);
  const std::uint64_t payload = bytes.size() - kHeader;
  std::memcpy(bytes.data() + 16, &payload, 8);
  fix_checksum(bytes);
  return bytes;
}

TEST(TreeIo, SkipsUnknownSections) {
  const Tree tree = testing::make_test_tree();
  const auto bytes = with_extra_section(encode_tree(tree), "XTRA", 0);
  EXPECT_EQ(decode_tree(bytes), tree);
}

TEST(TreeIo, RefusesUnknownCriticalSections) {
  const auto bytes = with_extra_section(encode_tree(testing::make_test_tree()), "XTRA", 1);
  EXPECT_THAT([&] { decode_tree(bytes, "f.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("section XTRA: required")));
}

TEST(TreeIo, JsonErrorsNameTheField) {
  const std::string base =
      R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"parent":-1,"parent_u":0,"level":0,"cvs":[[0,0,0,0.1],[0,0,1,CV]]}]})";
  auto with = [&](const std::string& cv) {
    std::string s = base;
    s.replace(s.find("CV"), 2, cv);
    return s;
  };
  EXPECT_THAT([&] { tree_from_json(with("1e999"), "a.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("a.json: JSON: number overflow parsing '1e999'")));
  EXPECT_THAT([&] { tree_from_json(with("\"x\""), "a.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("a.json: branches[0].cvs[1].radius: expected a number")));
  EXPECT_THAT([&] { tree_from_json(with("-0.5"), "a.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("a.json: branches[0].cvs[1].radius: negative")));
  EXPECT_THAT([&] { tree_from_json(with("NaN"), "a.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("a.json: JSON: parse error")));
  EXPECT_THAT([&] { tree_from_json(R"({"format":"other"})", "b.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("b.json: format: not a treekit tree")));
  EXPECT_THAT([&] { tree_from_json(R"({"format":"treekit-tree","version":9,"branches":[]})", "c.json"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("c.json: version: 9 is newer")));
}

TEST_F(TempDir, WriteThenReadBothKinds) {
  const Tree tree = testing::make_test_tree();
  write_tree(tree, dir_ / "t.tree");
  write_tree(tree, dir_ / "t.tree.json");
  EXPECT_EQ(read_tree(dir_ / "t.tree"), tree);
  EXPECT_EQ(read_tree(dir_ / "t.tree.json"), tree);
}

TEST_F(TempDir, InvalidTreeIsNotWrittenAtAll) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].cvs[1].radius = -1.0f;
  EXPECT_THROW(write_tree(tree, dir_ / "bad.tree"), InvalidTree);
  EXPECT_TRUE(fs::is_empty(dir_)) << "no output and no temporary may be left behind";
}

TEST_F(TempDir, ReadingAFileWithAnInvalidTreeNamesTheFile) {
  Tree tree = testing::make_test_tree();
  std::string json = tree_to_json(tree);
  // Detach branch 1 from its parent by editing the text.
  tree.branches[1].cvs[0].position.x += 1.0f;
  write_file_atomically(dir_ / "d.tree.json", tree_to_json(tree));
  EXPECT_THAT(
      [&] { read_tree(dir_ / "d.tree.json"); },
      ::testing::ThrowsMessage<InvalidTree>(HasSubstr("d.tree.json: branch 1: cvs[0]: does not start on its parent")));
}

// `treekit info` reads the SUMM section instead of decoding the tree: it must say exactly
// what compute_stats says of the tree read back, and be absent where it would not be true.
TEST_F(TempDir, TheStoredSummaryIsTheStatsOfTheTreeReadBack) {
  for (const Tree& tree :
       {testing::make_test_tree(), grow_tree(bundled_species_params("black_tupelo"), {.seed = 13})}) {
    write_tree(tree, dir_ / "s.tree");
    const std::optional<TreeSummary> summary = read_tree_summary(dir_ / "s.tree");
    ASSERT_TRUE(summary.has_value());
    const Tree back = read_tree(dir_ / "s.tree");
    const TreeStats want = compute_stats(back);
    const TreeStats& got = summary->stats;
    EXPECT_EQ(summary->style, back.style);
    EXPECT_EQ(got.branches, want.branches);
    EXPECT_EQ(got.cvs, want.cvs);
    EXPECT_EQ(got.leaves, want.leaves);
    EXPECT_EQ(got.height, want.height);
    EXPECT_EQ(got.trunk_base_radius, want.trunk_base_radius);
    EXPECT_EQ(got.bounds.min, want.bounds.min);
    EXPECT_EQ(got.bounds.max, want.bounds.max);
    EXPECT_EQ(got.binary_bytes, fs::file_size(dir_ / "s.tree"));
    EXPECT_EQ(got.quantized_bytes, want.quantized_bytes);
    ASSERT_EQ(got.levels.size(), want.levels.size());
    for (std::size_t l = 0; l < got.levels.size(); ++l) {
      EXPECT_EQ(got.levels[l].branches, want.levels[l].branches);
      EXPECT_EQ(got.levels[l].cvs, want.levels[l].cvs);
      EXPECT_EQ(got.levels[l].leaves, want.levels[l].leaves);
      EXPECT_EQ(got.levels[l].total_length, want.levels[l].total_length);
    }
  }
  // Quantised positions would make other lengths: no summary; nor in the text twin.
  const Tree tree = testing::make_test_tree();
  write_tree(tree, dir_ / "q.tree", {.quantize = true});
  EXPECT_FALSE(read_tree_summary(dir_ / "q.tree").has_value());
  write_tree(tree, dir_ / "t.tree.json");
  EXPECT_FALSE(read_tree_summary(dir_ / "t.tree.json").has_value());
  // The checksum still covers the whole file.
  std::vector<std::byte> bytes = encode_tree(tree);
  bytes.back() ^= std::byte{1};
  write_file_atomically(dir_ / "c.tree", bytes);
  EXPECT_THAT([&] { read_tree_summary(dir_ / "c.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("c.tree: header.checksum: mismatch")));
  write_file_atomically(dir_ / "f.tree", std::string_view("not a tree at all"));
  EXPECT_THAT([&] { read_tree_summary(dir_ / "f.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("f.tree: header: not a treekit .tree file")));
}

TEST_F(TempDir, MissingFileIsAClearError) {
  EXPECT_THAT([&] { read_tree(dir_ / "nope.tree"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("nope.tree: cannot open")));
}

}  // namespace
TEST(TreeIo, EncodedSizeIsTheSizeOfTheEncodingForEverySpeciesAndLayout) {
  for (const char* species : {"black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"}) {
    const Tree tree = grow_tree(bundled_species_params(species), {.seed = 3});
    for (const bool quantize : {false, true})
      EXPECT_EQ(encoded_tree_size(tree, {.quantize = quantize}), encode_tree(tree, {.quantize = quantize}).size())
          << species << (quantize ? " quantised" : "");
    Tree bare = tree;
    bare.leaves.clear();
    EXPECT_EQ(encoded_tree_size(bare), encode_tree(bare).size()) << species << " without leaves";
  }
}

}  // namespace treekit
