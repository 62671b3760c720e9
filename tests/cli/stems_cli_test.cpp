// Trees with several stems (a clump) through the command line: `info` reports the stems and
// the figures of each, whichever file kind holds the tree, and a tree on one trunk reports
// its one stem; `mesh`, `fillet` and `bind` take a clump and `check` proves what they write.

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "run_cli.h"
#include "test_trees.h"
#include "treekit/tree/stems.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/tree_stats.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::run_treekit;
using testing::shell_quote;

class StemsCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_stems_cli_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string arg(const std::string& name) const { return shell_quote((dir_ / name).string()); }
  nlohmann::json info_json(const std::string& name) const {
    const auto r = run_treekit("info --json " + arg(name));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(r.out);
  }
  fs::path dir_;
};

// The per-stem figures of `info --json` against compute_stats of the tree itself.
void expect_stems(const nlohmann::json& j, const Tree& tree) {
  const TreeStats s = compute_stats(tree);
  ASSERT_EQ(j["stems"], s.stems.size());
  ASSERT_EQ(j["per_stem"].size(), s.stems.size());
  for (std::size_t k = 0; k < s.stems.size(); ++k) {
    const nlohmann::json& e = j["per_stem"][k];
    const StemStats& st = s.stems[k];
    EXPECT_EQ(e["root"], st.root) << k;
    EXPECT_EQ(e["branches"], st.branches) << k;
    EXPECT_EQ(e["cvs"], st.cvs) << k;
    EXPECT_EQ(e["leaves"], st.leaves) << k;
    EXPECT_EQ(e["height"].get<float>(), st.height) << k;
    EXPECT_EQ(e["base_radius"].get<float>(), st.base_radius) << k;
    for (int a = 0; a < 3; ++a) EXPECT_EQ(e["base"][a].get<float>(), st.base[a]) << k;
  }
}

TEST_F(StemsCli, InfoReportsEveryStemOfAClumpInEveryFileKind) {
  const Tree clump = testing::make_clump_tree();
  write_tree(clump, dir_ / "clump.tree");
  write_tree(clump, dir_ / "clump.tree.json");
  write_tree(clump, dir_ / "small.tree", {.quantize = true});
  for (const char* name : {"clump.tree", "clump.tree.json"}) {
    SCOPED_TRACE(name);
    const nlohmann::json j = info_json(name);
    EXPECT_EQ(j["stems"], 5);
    expect_stems(j, clump);
    // 2 children on the even stems, 3 on the odd ones, a leaf on every child.
    for (std::size_t k = 0; k < 5; ++k) {
      EXPECT_EQ(j["per_stem"][k]["branches"], 3 + k % 2) << k;
      EXPECT_EQ(j["per_stem"][k]["leaves"], 2 + k % 2) << k;
      EXPECT_EQ(j["per_stem"][k]["root"], stem_roots(clump)[k]) << k;
    }
  }
  const nlohmann::json q = info_json("small.tree");  // decoded: positions quantised
  EXPECT_EQ(q["stems"], 5);
  for (std::size_t k = 0; k < 5; ++k) EXPECT_EQ(q["per_stem"][k]["branches"], 3 + k % 2) << k;
}

TEST_F(StemsCli, InfoOfOneTrunkReportsOneStemTheSameFromTheSummaryAndDecoded) {
  const Tree tree = testing::make_test_tree();
  write_tree(tree, dir_ / "one.tree");  // `info` reads its summary
  write_tree(tree, dir_ / "one.tree.json");
  const nlohmann::json a = info_json("one.tree"), b = info_json("one.tree.json");
  EXPECT_EQ(a["stems"], 1);
  expect_stems(a, tree);
  EXPECT_EQ(a["per_stem"], b["per_stem"]);
  EXPECT_EQ(a["per_stem"][0]["branches"], a["branches"]);
  EXPECT_EQ(a["per_stem"][0]["height"], a["height"]);
}

TEST_F(StemsCli, HumanInfoListsTheStemsOfAClumpOnly) {
  write_tree(testing::make_clump_tree(), dir_ / "clump.tree");
  const auto r = run_treekit("info " + arg("clump.tree"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("5 stems:"));
  EXPECT_THAT(r.out, HasSubstr("\n  3              4")) << r.out;  // stem rooted at branch 3 has 4 branches
  write_tree(testing::make_test_tree(), dir_ / "one.tree");
  const auto one = run_treekit("info " + arg("one.tree"));
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_THAT(one.out, Not(HasSubstr(" stems:")));
}

TEST_F(StemsCli, MeshFilletAndBindTakeAClumpAndCheckPassesWhatTheyWrite) {
  write_tree(testing::make_clump_tree(), dir_ / "clump.tree");
  const auto mesh = run_treekit("mesh " + arg("clump.tree") + " -o " + arg("tubes.obj") + " --verify");
  ASSERT_EQ(mesh.exit_code, 0) << mesh.err;
  const auto tubes = run_treekit("check --json " + arg("tubes.obj"));
  EXPECT_EQ(tubes.exit_code, 0) << tubes.out;
  EXPECT_EQ(nlohmann::json::parse(tubes.out)["component_count"], 17);  // one tube per branch

  const auto fillet = run_treekit("fillet " + arg("clump.tree") + " -o " + arg("hero.ply") +
                                  " --voxels-per-trunk-radius 6 --leaves none");
  ASSERT_EQ(fillet.exit_code, 0) << fillet.err;
  EXPECT_THAT(fillet.out, HasSubstr("clump of 5 stems, one surface each"));
  const auto hero = run_treekit("check --json " + arg("hero.ply"));
  EXPECT_EQ(hero.exit_code, 0) << hero.out;
  const auto bind = run_treekit("bind " + arg("hero.ply") + " " + arg("clump.tree") + " -o " + arg("clump.skin"));
  EXPECT_EQ(bind.exit_code, 0) << bind.err;
}

}  // namespace
}  // namespace treekit
