// Hostile and extreme input through the command line: every case here once crashed, hung,
// gave a silently wrong answer, wrote raw terminal escapes or ran out of memory late. Each
// must now end at once with a non-zero exit and a one-line message naming the file or option.

#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "run_cli.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using testing::CliResult;
using ::testing::HasSubstr;
using testing::line_count;
using ::testing::Not;
using testing::run_program;
using testing::run_treekit;
using testing::shell_quote;
using testing::slurp;

// Exit codes of a crash: 128 + SIGABRT / SIGSEGV, and timeout(1)'s 124 for a hang.
bool crashed_or_hung(int code) { return code == 134 || code == 139 || code == 124 || code == 137; }

// A minimal valid tree: a 4 m trunk of three CVs with one leaf of `leaf_scale` metres.
std::string tree_json(const std::string& species = "oak", const std::string& leaf_scale = "0.1") {
  return R"({"format":"treekit-tree","version":1,"style":{"species":")" + species +
         R"("},"branches":[{"id":0,"parent":-1,"parent_u":0,"level":0,"cvs":[[0,0,0,0.2],[0,0,2,0.15],[0,0,4,0.1]]}],)"
         R"("leaves":[{"branch":0,"u":0.9,"orientation":[1,0,0,0],"scale":)" +
         leaf_scale + "}]}\n";
}

const char* kBreeze = R"({"format":"treekit-forces","version":1,"seed":1,"wind":{"direction":[1,0,0],"speed":5}})";

std::uint32_t crc32(const std::byte* data, std::size_t n) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= static_cast<std::uint32_t>(data[i]);
    for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
  }
  return ~crc;
}

class Hardening : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_hardening_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string arg(const std::string& name) const { return shell_quote(path(name)); }
  void write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name, std::ios::binary) << text;
  }
  // treekit under timeout(1): a hang shows as exit 124 instead of stalling the suite.
  static CliResult run_limited(const std::string& args, int seconds = 20) {
    return run_program("/usr/bin/timeout", std::to_string(seconds) + " " + shell_quote(TREEKIT_CLI) + " " + args);
  }
  // Non-zero exit without a crash; the first line on stderr names `expect` (option errors
  // add CLI11's "Run with --help" line).
  void expect_refused(const std::string& args, const std::string& expect) {
    const CliResult r = run_limited(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_FALSE(crashed_or_hung(r.exit_code)) << args << " exit " << r.exit_code << ": " << r.err;
    EXPECT_THAT(r.err.substr(0, r.err.find('\n')), HasSubstr(expect)) << args;
    EXPECT_LE(line_count(r.err), 2) << r.err;
  }

  fs::path dir_;
};

// ---- 1. crashes on accepted input ---------------------------------------------------------

TEST_F(Hardening, RenderRefusesATreeWithAHugeLeaf) {
  write("leaf.tree.json", tree_json("oak", "1e18"));
  expect_refused("info " + arg("leaf.tree.json"), "leaf 0: scale");
  expect_refused("render " + arg("leaf.tree.json") + " -o " + arg("x.png") + " --size 32x32 --samples 1",
                 "leaf 0: scale");
  EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Hardening, RenderRefusesAMeshBeyondTheRenderersRange) {
  write("far.obj", "v 0 0 0\nv 1e18 0 0\nv 0 1e18 0\nf 1 2 3\n");
  expect_refused("render " + arg("far.obj") + " -o " + arg("x.png") + " --size 32x32 --samples 1", "extent");
  EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Hardening, ForestPlacementsFarAwayOrHugeAreRefused) {
  write("t.tree.json", tree_json());
  write("far.forest.json",
        R"({"format":"treekit-forest","instances":[{"tree":"t.tree.json","translation":[1e20,0,0]}]})");
  write("big.forest.json", R"({"format":"treekit-forest","instances":[{"tree":"t.tree.json","scale":1e30}]})");
  expect_refused("render " + arg("far.forest.json") + " -o " + arg("x.png") + " --size 32x32 --samples 1",
                 "instances[0].translation[0]");
  expect_refused("render " + arg("big.forest.json") + " -o " + arg("x.png") + " --size 32x32 --samples 1",
                 "instances[0].scale");
  // Inside the accepted ranges the scene still has to fit the renderer: a 2 km tree (valid)
  // scaled a thousandfold (valid) reaches 2000 km up.
  write("tall.tree.json",
        R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"parent":-1,"parent_u":0,"level":0,)"
        R"("cvs":[[0,0,0,1],[0,0,2000,0.5]]}]})");
  write("edge.forest.json", R"({"format":"treekit-forest","instances":[{"tree":"tall.tree.json","scale":1000}]})");
  expect_refused("render " + arg("edge.forest.json") + " -o " + arg("x.png") + " --size 32x32 --samples 1", "extent");
}

class HardeningAnim : public Hardening {
 protected:
  void SetUp() override {
    Hardening::SetUp();
    write("t.tree.json", tree_json());
    write("breeze.json", kBreeze);
    ASSERT_EQ(run_treekit("mesh " + arg("t.tree.json") + " -o " + arg("t.obj") + " --leaves none").exit_code, 0);
    ASSERT_EQ(run_treekit("bind " + arg("t.obj") + " " + arg("t.tree.json") + " -o " + arg("t.skin")).exit_code, 0);
    ASSERT_EQ(run_treekit("animate " + arg("t.tree.json") + " --forces " + arg("breeze.json") + " --frames 0-1 -o " +
                          arg("good.treeanim"))
                  .exit_code,
              0);
    const std::string s = slurp(path("good.treeanim"));
    good_.resize(s.size());
    std::memcpy(good_.data(), s.data(), s.size());
    ASSERT_GT(good_.size(), 56u + 8u);
  }
  // A copy of the cache with header fields replaced and the payload cut to `payload_bytes`,
  // with a valid checksum, so only the checks of the fields themselves can refuse it.
  void forge(const std::string& name, std::int32_t first_frame, std::uint32_t frame_count, std::size_t payload_bytes) {
    std::vector<std::byte> b(good_.begin(), good_.begin() + 56 + payload_bytes);
    std::memcpy(&b[24], &first_frame, 4);
    std::memcpy(&b[28], &frame_count, 4);
    const std::uint64_t size = payload_bytes;
    std::memcpy(&b[40], &size, 8);
    const std::uint32_t crc = crc32(b.data() + 56, payload_bytes);
    std::memcpy(&b[48], &crc, 4);
    std::ofstream(dir_ / name, std::ios::binary)
        .write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
  }
  std::string deform(const std::string& anim, const std::string& out) const {
    return "deform " + arg("t.skin") + " " + arg("t.tree.json") + " --anim " + arg(anim) + " -o " + arg(out);
  }
  std::vector<std::byte> good_;
};

TEST_F(HardeningAnim, AnimationWithoutFramesIsRefused) {
  forge("empty.treeanim", 0, 0, 8);  // the tree table alone
  expect_refused(deform("empty.treeanim", "out.glb"), "frame_count: 0");
  expect_refused(deform("empty.treeanim", "out_%04d.ply"), "frame_count: 0");
  EXPECT_FALSE(fs::exists(path("out.glb")));
}

TEST_F(HardeningAnim, AnimationEndingPastTheLastFrameNumberIsRefused) {
  forge("late.treeanim", 2147483647, 2, good_.size() - 56);
  expect_refused(deform("late.treeanim", "out.glb"), "largest frame number");
}

TEST_F(HardeningAnim, AnimationSizeOverflowIsRefused) {
  // 2 x 2^31 branches x 2^30 frames x 12 bytes wraps to 0 in 64 bits: the forged file has
  // only its tree table and would pass a size check that does not look for overflow.
  std::vector<std::byte> b(good_.begin(), good_.begin() + 56 + 16);
  const std::uint32_t frames = 0x40000000u, trees = 2, branches = 0x80000000u;
  const std::uint64_t size = 16;  // two tree entries, no bends
  std::memcpy(&b[28], &frames, 4);
  std::memcpy(&b[32], &trees, 4);
  std::memcpy(&b[40], &size, 8);
  std::memcpy(&b[56], &branches, 4);
  std::memcpy(&b[64], &branches, 4);
  const std::uint32_t crc = crc32(b.data() + 56, 16);
  std::memcpy(&b[48], &crc, 4);
  std::ofstream(dir_ / "wrap.treeanim", std::ios::binary)
      .write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
  expect_refused("pose " + arg("t.tree.json") + " --anim " + arg("wrap.treeanim") + " --frame 0 -o " + arg("p.tree"),
                 "payload bytes hold");
}

// ---- 5. silent wrong answers ----------------------------------------------------------------

TEST_F(Hardening, WindBeyondFloatRangeIsRefused) {
  write("t.tree.json", tree_json());
  write("gale.json", R"({"format":"treekit-forces","wind":{"direction":[1,0,0],"speed":1e39}})");
  expect_refused("pose " + arg("t.tree.json") + " --forces " + arg("gale.json") + " --time 1 -o " + arg("p.tree"),
                 "wind.speed");
  write("gale2.json", R"({"format":"treekit-forces","wind":{"direction":[1e39,0,0],"speed":5}})");
  expect_refused("pose " + arg("t.tree.json") + " --forces " + arg("gale2.json") + " --time 1 -o " + arg("p.tree"),
                 "wind.direction[0]");
  EXPECT_FALSE(fs::exists(path("p.tree")));
}

TEST_F(Hardening, ForestRotationOutsideFloatRangeStillRoundTrips) {
  write("t.tree.json", tree_json());
  write("breeze.json", kBreeze);
  write("r.forest.json",
        R"({"format":"treekit-forest","instances":[{"tree":"t.tree.json","rotation":[1e300,0,0,1e300]}]})");
  const CliResult r = run_treekit("pose " + arg("r.forest.json") + " --forces " + arg("breeze.json") + " --time 0 -o " +
                                  arg("posed.forest.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(slurp(path("posed.forest.json")), Not(HasSubstr("null")));
  // What was written reads back: a 90-degree turn about z, not NaNs.
  const CliResult again = run_treekit("pose " + arg("posed.forest.json") + " --forces " + arg("breeze.json") +
                                      " --time 0 -o " + arg("again.forest.json"));
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(slurp(path("posed.forest.json")), HasSubstr("0.70710"));
}

TEST_F(Hardening, DocumentedInclusiveBoundsAreAccepted) {
  write("p.json", R"({"name":"edge","params":{"Levels":1,"LobeDepth":0.99,"LeafScaleV":0.99}})");
  const CliResult r = run_treekit("grow --params " + arg("p.json") + " --no-leaves -o " + arg("t.tree"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  write("q.json", R"({"name":"edge","params":{"Levels":1,"LobeDepth":0.9901}})");
  expect_refused("grow --params " + arg("q.json") + " -o " + arg("u.tree"), "LobeDepth");
}

TEST_F(Hardening, SeedsOutsideTheirTypeAreRefusedNotWrapped) {
  expect_refused("grow --species quaking_aspen --levels 1 --seed -1 -o " + arg("a.tree"), "--seed");
  expect_refused("grow --species quaking_aspen --levels 1 --seed 99999999999999999999 -o " + arg("b.tree"), "--seed");
  EXPECT_EQ(
      run_treekit("grow --species quaking_aspen --levels 1 --seed 18446744073709551615 -o " + arg("c.tree")).exit_code,
      0);
  write("t.tree.json", tree_json());
  expect_refused("render " + arg("t.tree.json") + " -o " + arg("x.png") + " --seed 4294967296", "--seed");
}

TEST_F(Hardening, RenderOptionsOutOfRangeAreRefused) {
  write("t.tree.json", tree_json());
  write("breeze.json", kBreeze);
  const std::string base = "render " + arg("t.tree.json") + " -o " + arg("x.png") + " --size 16x16 --samples 1 ";
  expect_refused(base + "--exposure nan", "--exposure");
  expect_refused(base + "--exposure inf", "--exposure");
  expect_refused(base + "--forces " + arg("breeze.json") + " --filmstrip 0:1:2 --columns -5", "--columns");
  expect_refused(base + "--fov 0", "--fov");
  expect_refused(base + "--fov 180", "--fov");
  EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Hardening, QuantizeWithJsonOutputIsRefused) {
  write("t.tree.json", tree_json());
  expect_refused("grow --species quaking_aspen --levels 1 --quantize -o " + arg("g.tree.json"), "quantize");
  expect_refused("convert " + arg("t.tree.json") + " " + arg("c.tree.json") + " --quantize", "quantize");
  EXPECT_FALSE(fs::exists(path("g.tree.json")));
  EXPECT_FALSE(fs::exists(path("c.tree.json")));
}

// ---- 6. terminal and paths ------------------------------------------------------------------

TEST_F(Hardening, FifosAreRefusedNotWaitedOn) {
  ASSERT_EQ(::mkfifo(path("pipe.tree").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo(path("pipe.ply").c_str(), 0600), 0);
  expect_refused("info " + arg("pipe.tree"), "pipe");
  expect_refused("check " + arg("pipe.ply"), "pipe");
  write("f.forest.json", R"({"format":"treekit-forest","instances":[{"tree":"pipe.tree"}]})");
  expect_refused("render " + arg("f.forest.json") + " -o " + arg("x.png") + " --size 16x16", "pipe");
  expect_refused("info /dev/zero", "device");
}

TEST_F(Hardening, UntrustedTextReachesTheTerminalEscaped) {
  write("t.tree.json", tree_json("\\u001b]0;owned\\u0007\\u001b[2J"));
  const CliResult r = run_treekit("info " + arg("t.tree.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.find('\x1b'), std::string::npos) << r.out;
  EXPECT_THAT(r.out, HasSubstr("\\x1b]0;owned\\x07"));
  // A file name with escapes in an error message.
  const CliResult missing = run_treekit("info " + shell_quote(path("a\x1b[31mred.tree")));
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_EQ(missing.err.find('\x1b'), std::string::npos) << missing.err;
  EXPECT_THAT(missing.err, HasSubstr("a\\x1b[31mred.tree"));
}

// Regression: CLI11's own messages (an unknown option, a value it does not accept) echoed
// what was typed raw, terminal escapes and all.
TEST_F(Hardening, OptionParseErrorsEchoTypedTextEscaped) {
  write("t.tree.json", tree_json());
  const std::string cases[] = {
      "grow -o " + arg("g.tree") + " " + shell_quote("--\x1b[31mred"),
      "fillet " + arg("t.tree.json") + " -o " + arg("h.ply") + " --leaves " + shell_quote("\x1b]0;owned\x07"),
      "render " + arg("t.tree.json") + " -o " + arg("x.png") + " --size 16x16 " + shell_quote("-\x1b[2J"),
      "grow --species " + shell_quote("\x1b[31mred") + " -o " + arg("g.tree"),
  };
  for (const std::string& args : cases) {
    const CliResult r = run_limited(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_FALSE(crashed_or_hung(r.exit_code)) << args << " exit " << r.exit_code << ": " << r.err;
    for (const char c : r.err)
      EXPECT_TRUE(c == '\n' || (static_cast<unsigned char>(c) >= 0x20 && c != 0x7f))
          << args << ": control character " << int(static_cast<unsigned char>(c)) << " in " << r.err;
    EXPECT_THAT(r.err, HasSubstr("\\x1b")) << args;  // shown, as an escape
    EXPECT_LE(line_count(r.err), 2) << r.err;
  }
  EXPECT_FALSE(fs::exists(path("g.tree")));
  EXPECT_FALSE(fs::exists(path("h.ply")));
}

TEST_F(Hardening, JsonErrorsDoNotEchoWholeLines) {
  // A forest pointing at a file that is not JSON, all on one long line.
  // The parser quotes the token it was reading: here an unterminated string of 5000 bytes
  // stopped by an escape character.
  write("secret.tree.json", "\"" + std::string(5000, 'k') + "\x1b[2J trailing");
  write("f.forest.json", R"({"format":"treekit-forest","instances":[{"tree":"secret.tree.json"}]})");
  const CliResult r = run_treekit("render " + arg("f.forest.json") + " -o " + arg("x.png") + " --size 16x16");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(line_count(r.err), 1);
  EXPECT_LT(r.err.size(), 600u) << r.err.size();
  EXPECT_EQ(r.err.find('\x1b'), std::string::npos);
  write("bad.forest.json", "{\"format\": \"" + std::string(5000, 'z') + "\x1b[2J");
  const CliResult f = run_treekit("render " + arg("bad.forest.json") + " -o " + arg("x.png"));
  EXPECT_NE(f.exit_code, 0);
  EXPECT_LT(f.err.size(), 600u) << f.err.size();
  EXPECT_EQ(f.err.find('\x1b'), std::string::npos);
}

TEST_F(Hardening, ForeignBinaryIsNamedBeforeItIsReadWhole) {
  // 3 GiB of holes: with a 1 GiB address-space limit, reading it whole cannot succeed, so only
  // a header check before the read names the file as foreign.
  {
    std::ofstream big(dir_ / "big.tree", std::ios::binary);
    big << "NOTATREE";
  }
  fs::resize_file(dir_ / "big.tree", std::uintmax_t{3} << 30);
  const CliResult r = run_program("/bin/sh", "-c " + shell_quote("ulimit -v 1000000; exec " + shell_quote(TREEKIT_CLI) +
                                                                 " info " + arg("big.tree")));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("wrong magic number")) << r.err;
}

TEST_F(Hardening, UnknownCommandWithHelpFails) {
  const CliResult r = run_treekit("grwo --help");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("unknown command 'grwo'"));
  EXPECT_EQ(run_treekit("grow --help").exit_code, 0);
  EXPECT_EQ(run_treekit("--help").exit_code, 0);
}

// ---- 4. limits found up front -----------------------------------------------------------------

TEST_F(Hardening, OversizedWorkIsRefusedUpFront) {
  write("t.tree.json", tree_json());
  write("breeze.json", kBreeze);
  expect_refused("grow --species black_tupelo --levels 9 -o " + arg("g.tree"), "branches");
  expect_refused("animate " + arg("t.tree.json") + " --forces " + arg("breeze.json") + " --frames 0-10000000 -o " +
                     arg("a.treeanim"),
                 "frames");
  expect_refused("render " + arg("t.tree.json") + " -o " + arg("x.png") + " --size 16384x16384", "pixels");
  expect_refused("mesh " + arg("t.tree.json") + " -o " + arg("m.obj") + " --tolerance 1e-9", "--tolerance");
  EXPECT_FALSE(fs::exists(path("g.tree")));
  EXPECT_FALSE(fs::exists(path("a.treeanim")));
}

// Regression: a forest's triangles were counted only once every instance was meshed (200
// black tupelos: 22 s and 1.3 GB of meshing before the refusal). They are estimated from the
// trees before any mesh is built, and refused in one line with the figure and the budget.
TEST_F(Hardening, ForestRenderOverTheTriangleBudgetIsRefusedBeforeMeshing) {
  ASSERT_EQ(run_treekit("grow --species black_tupelo --seed 1 -o " + arg("bt.tree")).exit_code, 0);
  std::string forest = R"({"format":"treekit-forest","instances":[)";
  for (int i = 0; i < 200; ++i)
    forest += std::string(i ? "," : "") + R"({"tree":"bt.tree","translation":[)" + std::to_string(20 * (i % 15)) + "," +
              std::to_string(20 * (i / 15)) + ",0]}";
  write("grove.forest.json", forest + "]}\n");
  write("breeze.json", R"({"wind": {"direction": [1, 0, 0], "speed": 4}})");
  // A fixed budget (3.73 GiB) that the posed forest in full detail (each tree meshed in
  // place: about 22 GiB) exceeds on any machine.
  const std::string render = "env TREEKIT_MEMORY_BUDGET=4000000000 " + shell_quote(TREEKIT_CLI) + " render " +
                             arg("grove.forest.json") + " -o " + arg("x.png") + " --size 64x64 --samples 1 --forces " +
                             arg("breeze.json") + " --full-detail";
  const CliResult r = run_program("/usr/bin/timeout", "60 " + render);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("render " + path("grove.forest.json") + ": 200 trees, an estimated "));
  EXPECT_THAT(r.err, HasSubstr("more than the 3.73 GiB budget (TREEKIT_MEMORY_BUDGET)"));
  EXPECT_FALSE(fs::exists(path("x.png")));
  // On a terminal the progress bar shows every stage: the refusal comes before "meshing".
  // (script runs the command with $SHELL; sh, without OLDPWD, looks at no folder of the
  // caller's, which scripts/reads_inside.sh would count.)
  if (fs::exists("/usr/bin/script")) {
    const CliResult tty = run_program(
        "/usr/bin/env", "-u OLDPWD SHELL=/bin/sh /usr/bin/script -qec " + shell_quote(render) + " /dev/null");
    EXPECT_THAT(tty.out, HasSubstr("an estimated ")) << tty.out;
    EXPECT_THAT(tty.out, Not(HasSubstr("meshing"))) << tty.out;
  }
  // At the detail each tree's size on screen needs (the default), the posed forest fits.
  const CliResult detail =
      run_program("/usr/bin/timeout", "120 env TREEKIT_MEMORY_BUDGET=4000000000 " + shell_quote(TREEKIT_CLI) +
                                          " render " + arg("grove.forest.json") + " -o " + arg("posed.png") +
                                          " --size 64x64 --samples 1 --forces " + arg("breeze.json"));
  EXPECT_EQ(detail.exit_code, 0) << detail.err;
  EXPECT_TRUE(fs::exists(path("posed.png")));
  // At rest the 200 instances share one copy of the tree, and fit the same budget.
  const CliResult rest = run_program(
      "/usr/bin/timeout", "120 env TREEKIT_MEMORY_BUDGET=4000000000 " + shell_quote(TREEKIT_CLI) + " render " +
                              arg("grove.forest.json") + " -o " + arg("rest.png") + " --size 64x64 --samples 1");
  EXPECT_EQ(rest.exit_code, 0) << rest.err;
  EXPECT_TRUE(fs::exists(path("rest.png")));
}

TEST_F(HardeningAnim, DeformFrameRangeIsBoundedUpFront) {
  expect_refused("deform " + arg("t.skin") + " " + arg("t.tree.json") + " --forces " + arg("breeze.json") +
                     " --frames 0-2147483647 -o " + arg("out.glb"),
                 "--frames");
}

TEST_F(HardeningAnim, AnimateMemoryBudgetNamesTheFigure) {
  const CliResult r = run_program("/usr/bin/env", "TREEKIT_MEMORY_BUDGET=1000 " + shell_quote(TREEKIT_CLI) +
                                                      " animate " + arg("t.tree.json") + " --forces " +
                                                      arg("breeze.json") + " --frames 0-999 -o " + arg("a.treeanim"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("more than the 1000 bytes budget (TREEKIT_MEMORY_BUDGET)")) << r.err;
  EXPECT_FALSE(fs::exists(path("a.treeanim")));
}

}  // namespace
}  // namespace treekit
