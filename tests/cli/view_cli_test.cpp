// `treekit view` end to end, without a browser (tests/viewer/ opens the pages in one): the
// page is one self-contained file holding the GLB byte for byte and the viewer's script, and
// what is not a whole GLB is refused in one line naming the file, with nothing written.

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "run_cli.h"
#include "test_trees.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::line_count;
using testing::run_treekit;
using testing::shell_quote;
using testing::slurp;

std::string decode_base64(const std::string& text) {
  auto digit = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::string out;
  std::uint32_t bits = 0;
  int count = 0;
  for (const char c : text) {
    const int d = digit(c);
    if (d < 0) continue;  // padding and line breaks
    bits = (bits << 6) | std::uint32_t(d);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out += char((bits >> count) & 0xFF);
    }
  }
  return out;
}

// Every occurrence of `needle` in `text`.
std::size_t occurrences(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

std::string le32(std::uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[std::size_t(i)] = char((v >> (8 * i)) & 0xFF);
  return s;
}

// A GLB of one JSON chunk (padded with spaces to 4 bytes).
std::string glb_of_json(std::string json, std::uint32_t version = 2) {
  while (json.size() % 4) json += ' ';
  const std::uint32_t length = 12 + 8 + std::uint32_t(json.size());
  return "glTF" + le32(version) + le32(length) + le32(std::uint32_t(json.size())) + "JSON" + json;
}

class ViewCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_view_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string arg(const std::string& name) const { return shell_quote(path(name)); }
  void write(const std::string& name, const std::string& bytes) const {
    std::ofstream(dir_ / name, std::ios::binary) << bytes;
  }
  // A GLB of a small tree, written by `treekit mesh`.
  void mesh_glb(const std::string& name) const {
    write_tree(testing::make_test_tree(3, 2), dir_ / "t.tree");
    const auto r = run_treekit("mesh " + arg("t.tree") + " -o " + arg(name) + " --tolerance 0.01");
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  // `view IN -o page.html` refused in one line naming `input` and `problem`; no page, no
  // temporary left, and a page that was already there keeps its bytes.
  void expect_refused(const std::string& input, const std::string& problem) const {
    write("page.html", "an earlier page");
    const auto r = run_treekit("view " + arg(input) + " -o " + arg("page.html"));
    EXPECT_NE(r.exit_code, 0) << input;
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(path(input))) << input;
    EXPECT_THAT(r.err, HasSubstr(problem)) << input;
    EXPECT_EQ(r.out, "");
    EXPECT_EQ(slurp(path("page.html")), "an earlier page") << input;
    for (const auto& e : fs::directory_iterator(dir_))
      EXPECT_NE(e.path().filename().string().front(), '.') << "temporary left: " << e.path();
  }
  fs::path dir_;
};

TEST_F(ViewCli, WritesOneSelfContainedPageHoldingTheGlb) {
  mesh_glb("t.glb");
  const auto r = run_treekit("view " + arg("t.glb") + " -o " + arg("page.html") + " --title " +
                             shell_quote("a <small> & 'quoted' tree"));
  if (!TREEKIT_VIEWER_BUNDLED) {
    EXPECT_NE(r.exit_code, 0);
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr("without the viewer page's script"));
    EXPECT_FALSE(fs::exists(path("page.html")));
    GTEST_SKIP() << "treekit was built without the viewer's script (viewer/node_modules or node missing): "
                    "only its refusal was checked";
  }
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(line_count(r.out), 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr(path("page.html") + ": "));
  EXPECT_THAT(r.out, HasSubstr("2 scenes and 0 animations"));  // merged leaves, and instanced in a second
  EXPECT_THAT(r.out, HasSubstr(" page (viewer "));
  const std::string page = slurp(path("page.html"));
  EXPECT_EQ(page.rfind("<!DOCTYPE html>\n", 0), 0u);
  EXPECT_THAT(page, HasSubstr("<title>a &lt;small&gt; &amp; &#39;quoted&#39; tree</title>"));

  // The GLB, base64 in its own element, is the input byte for byte.
  const std::string open = "<script id=\"treekit-glb\" type=\"application/octet-stream\">\n";
  const std::size_t begin = page.find(open);
  ASSERT_NE(begin, std::string::npos);
  const std::size_t end = page.find("</script>", begin);
  ASSERT_NE(end, std::string::npos);
  EXPECT_EQ(decode_base64(page.substr(begin + open.size(), end - begin - open.size())), slurp(path("t.glb")));

  // Two scripts, both inline: the GLB and the viewer (three.js within it). Nothing names a
  // file or address to load: no src, no link, no stylesheet import, no dynamic import, and
  // the one URL in three.js is XHTML's namespace name (createElementNS), which is never
  // fetched. The browser test watches the requests the page makes.
  EXPECT_EQ(occurrences(page, "<script"), 2u);
  EXPECT_EQ(occurrences(page, "</script"), 2u);
  EXPECT_THAT(page, HasSubstr("treekitViewer"));
  for (const char* loads : {"<script src", " src=", "<link", "<iframe", "<img", "@import", "import(", "url(http"})
    EXPECT_EQ(occurrences(page, loads), 0u) << loads;
  for (const char* scheme : {"http://", "https://"}) {
    std::size_t at = page.find(scheme);
    for (; at != std::string::npos; at = page.find(scheme, at + 1))
      EXPECT_EQ(page.compare(at, 28, "http://www.w3.org/1999/xhtml"), 0) << page.substr(at, 80);
  }

  // The same GLB, the same page; the default title is the GLB's name.
  ASSERT_EQ(run_treekit("view " + arg("t.glb") + " -o " + arg("again.html")).exit_code, 0);
  const std::string again = slurp(path("again.html"));
  EXPECT_THAT(again, HasSubstr("<title>t.glb</title>"));
  ASSERT_EQ(run_treekit("view " + arg("t.glb") + " -o " + arg("again2.html")).exit_code, 0);
  EXPECT_EQ(slurp(path("again2.html")), again);
}

TEST_F(ViewCli, WhatIsNotAWholeGlbIsRefusedAndNoPageWritten) {
  if (!TREEKIT_VIEWER_BUNDLED) GTEST_SKIP() << "treekit was built without the viewer's script";
  mesh_glb("t.glb");
  const std::string glb = slurp(path("t.glb"));
  write("half.glb", glb.substr(0, glb.size() / 2));
  expect_refused("half.glb", "(truncated)");
  write("longer.glb", glb + std::string(8, '\0'));
  expect_refused("longer.glb", "header says");
  write("header.glb", glb.substr(0, 10));
  expect_refused("header.glb", "shorter than its header");
  expect_refused("t.tree", "not a GLB");
  write("t.ply", "ply\nformat ascii 1.0\nend_header\n");
  expect_refused("t.ply", "not a GLB");
  write("empty.glb", "");
  expect_refused("empty.glb", "not a GLB");
  std::string v1 = glb;
  v1[4] = 1;
  write("v1.glb", v1);
  expect_refused("v1.glb", "GLB version 1, expected 2");
  write("chunk.glb", "glTF" + le32(2) + le32(24) + le32(100) + "JSON" + "{}  ");  // a chunk longer than the file
  expect_refused("chunk.glb", "100 bytes run past the end of the file");
  write("tail.glb", glb_of_json("{}") + "tail");  // 4 bytes after the chunks, too few for a chunk header
  std::string tail = slurp(path("tail.glb"));
  tail.replace(8, 4, le32(std::uint32_t(tail.size())));
  write("tail.glb", tail);
  expect_refused("tail.glb", "its header runs past the end of the file");
  expect_refused("missing.glb", "cannot open");
  write("bin.glb", "glTF" + le32(2) + le32(20) + le32(0) + "BIN" + std::string(1, '\0'));
  expect_refused("bin.glb", "the first GLB chunk is not JSON");
  write("text.glb", glb_of_json("not json"));
  expect_refused("text.glb", "not a JSON object");
  // What a page opened from disk could not load: a buffer or image in a file beside it.
  write("outside.glb", glb_of_json(R"({"asset":{"version":"2.0"},"buffers":[{"uri":"t.bin","byteLength":4}]})"));
  expect_refused("outside.glb", "buffers[0] refers to 't.bin' outside the GLB");
  write("image.glb", glb_of_json(R"({"asset":{"version":"2.0"},"images":[{"uri":"https://example.com/bark.png"}]})"));
  expect_refused("image.glb", "images[0] refers to 'https://example.com/bark.png' outside the GLB");
  write("draco.glb", glb_of_json(R"({"asset":{"version":"2.0"},"extensionsRequired":["KHR_draco_mesh_compression"]})"));
  expect_refused("draco.glb", "it needs KHR_draco_mesh_compression, whose decoder the page does not carry");
  // A buffer in a data: URI is inside the GLB.
  write(
      "data.glb",
      glb_of_json(
          R"({"asset":{"version":"2.0"},"buffers":[{"uri":"data:application/octet-stream;base64,AAAAAA==","byteLength":4}]})"));
  const auto ok = run_treekit("view " + arg("data.glb") + " -o " + arg("data.html"));
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_THAT(ok.out, HasSubstr("0 scenes and 0 animations"));
}

TEST_F(ViewCli, ThePageMayNotReplaceItsGlbAndNeedsAnOutput) {
  if (!TREEKIT_VIEWER_BUNDLED) GTEST_SKIP() << "treekit was built without the viewer's script";
  mesh_glb("t.glb");
  const std::string glb = slurp(path("t.glb"));
  const auto same = run_treekit("view " + arg("t.glb") + " -o " + arg("t.glb"));
  EXPECT_NE(same.exit_code, 0);
  EXPECT_EQ(line_count(same.err), 1) << same.err;
  EXPECT_THAT(same.err, HasSubstr("is the same file as"));
  EXPECT_EQ(slurp(path("t.glb")), glb);
  const auto none = run_treekit("view " + arg("t.glb"));
  EXPECT_NE(none.exit_code, 0);
  EXPECT_THAT(none.err, HasSubstr("--output"));
}

}  // namespace
}  // namespace treekit
