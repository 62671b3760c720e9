// Atomic outputs: exclusive, unpredictable temporaries beside the final file, symlinks never
// written through, groups of files that appear together or not at all.

#include "treekit/tree/file_util.h"

#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <random>
#include <span>

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class FileUtil : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_file_util_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    testing::set_temp_name_source(nullptr);
    set_output_cancel_flag(nullptr);
    fs::remove_all(dir_);
  }
  void write(const fs::path& p, const std::string& text) const { std::ofstream(p, std::ios::binary) << text; }
  // Names in the folder, sorted.
  std::set<std::string> entries(const fs::path& folder) const {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(folder)) names.insert(e.path().filename().string());
    return names;
  }
  fs::path dir_;
};

// The review's attack: a symlink planted at the name the old writer used ("<out>.tmp-<pid>")
// made it overwrite the symlink's target.
TEST_F(FileUtil, SymlinkAtTheOldPredictableTempNameIsNotFollowed) {
  const fs::path victim = dir_ / "victim.txt";
  write(victim, "precious");
  const fs::path out = dir_ / "out.tree";
  const fs::path planted = dir_ / ("out.tree.tmp-" + std::to_string(::getpid()));
  fs::create_symlink(victim, planted);
  write_file_atomically(out, std::string("new bytes"));
  EXPECT_EQ(slurp(victim), "precious");
  EXPECT_TRUE(fs::is_symlink(planted));
  EXPECT_EQ(fs::read_symlink(planted), victim);
  EXPECT_EQ(slurp(out), "new bytes");
  EXPECT_FALSE(fs::is_symlink(out));
}

// A symlink at the final path is replaced by the new file; its target keeps its bytes.
// A large input is read in pieces with the cancel flag checked between them: it stops when
// asked, and otherwise gives every byte.
TEST_F(FileUtil, ReadingALargeFileStopsWhenCancelled) {
  std::string text(20u << 20, '\0');
  for (std::size_t i = 0; i < text.size(); ++i) text[i] = char(i * 2654435761u >> 24);
  write(dir_ / "big.bin", text);
  std::atomic<bool> stop{true};
  Progress progress;
  progress.cancel = &stop;
  ReadFileOptions options;
  options.progress = &progress;
  EXPECT_THROW(read_file_bytes(dir_ / "big.bin", options), Cancelled);
  stop = false;
  const std::vector<std::byte> bytes = read_file_bytes(dir_ / "big.bin", options);
  ASSERT_EQ(bytes.size(), text.size());
  EXPECT_EQ(std::memcmp(bytes.data(), text.data(), text.size()), 0);
}

TEST_F(FileUtil, SymlinkAtTheFinalPathIsReplacedNotWrittenThrough) {
  const fs::path victim = dir_ / "victim.txt";
  write(victim, "precious");
  const fs::path out = dir_ / "out.png";
  fs::create_symlink(victim, out);
  write_file_atomically(out, std::string("picture"));
  EXPECT_EQ(slurp(victim), "precious");
  EXPECT_FALSE(fs::is_symlink(out));
  EXPECT_EQ(slurp(out), "picture");
}

TEST_F(FileUtil, TempNamesAreUnpredictableShortAndBesideTheFinalFile) {
  const fs::path out = dir_ / "a.tree";
  AtomicOutput first(out);
  AtomicOutput second(out);
  EXPECT_NE(first.temp_path(), second.temp_path());
  for (const AtomicOutput* o : {&first, &second}) {
    const std::string name = o->temp_path().filename().string();
    EXPECT_EQ(o->temp_path().parent_path(), dir_);
    EXPECT_EQ(name.rfind(".tk-", 0), 0u) << name;
    EXPECT_LE(name.size(), 20u) << name;
    EXPECT_EQ(name.find("a.tree"), std::string::npos) << name;
    EXPECT_EQ(name.find(std::to_string(::getpid())), std::string::npos) << name;
    EXPECT_TRUE(fs::is_regular_file(o->temp_path()));  // created at once, exclusively
  }
  // Many names, no repeats: not a counter or a pid.
  std::set<std::string> names;
  for (int i = 0; i < 50; ++i) names.insert(AtomicOutput(out).temp_path().filename().string());
  EXPECT_EQ(names.size(), 50u);
}

std::uint64_t g_fake = 0;
std::uint64_t fake_source() { return g_fake++; }
std::uint64_t stuck_source() { return 0xabc; }

// O_EXCL: a file already at the name drawn is never opened, truncated or replaced; the
// writer draws another name.
TEST_F(FileUtil, ExistingFileAtATempNameIsNeverTruncated) {
  testing::set_temp_name_source(fake_source);
  g_fake = 7;
  const fs::path taken = dir_ / ".tk-000000000007";
  write(taken, "someone else's");
  write_file_atomically(dir_ / "out.bin", std::string("mine"));
  EXPECT_EQ(slurp(taken), "someone else's");
  EXPECT_EQ(slurp(dir_ / "out.bin"), "mine");
  EXPECT_EQ(g_fake, 9u) << "the taken name is skipped, the next one used";
  EXPECT_EQ(entries(dir_), (std::set<std::string>{".tk-000000000007", "out.bin"}));

  // A symlink at the name drawn is not followed either.
  g_fake = 20;
  write(dir_ / "victim", "precious");
  fs::create_symlink(dir_ / "victim", dir_ / ".tk-000000000014");
  write_file_atomically(dir_ / "out.bin", std::string("again"));
  EXPECT_EQ(slurp(dir_ / "victim"), "precious");
  EXPECT_EQ(slurp(dir_ / "out.bin"), "again");
}

TEST_F(FileUtil, EveryNameTakenFailsWithoutTouchingAnything) {
  testing::set_temp_name_source(stuck_source);
  write(dir_ / ".tk-000000000abc", "someone else's");
  write(dir_ / "out.bin", "earlier");
  try {
    write_file_atomically(dir_ / "out.bin", std::string("new"));
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("out.bin"));
  }
  EXPECT_EQ(slurp(dir_ / ".tk-000000000abc"), "someone else's");
  EXPECT_EQ(slurp(dir_ / "out.bin"), "earlier");
}

// The old "<name>.tmp-<pid>" made a legal 250-byte name 260 bytes long, beyond NAME_MAX.
TEST_F(FileUtil, A250ByteFileNameCanBeWritten) {
  const std::string name = std::string(245, 'n') + ".tree";
  ASSERT_EQ(name.size(), 250u);
  write_file_atomically(dir_ / name, std::string("long"));
  EXPECT_EQ(slurp(dir_ / name), "long");
  OutputGroup group;
  write_file_atomically(dir_ / (std::string(246, 'm') + ".obj"), std::string("in a group"));
  group.commit();
  EXPECT_EQ(slurp(dir_ / (std::string(246, 'm') + ".obj")), "in a group");
}

TEST_F(FileUtil, NewFilesGetMode0666LessTheUmask) {
  const mode_t old = ::umask(027);
  write_file_atomically(dir_ / "m.txt", std::string("x"));
  ::umask(old);
  struct stat st {};
  ASSERT_EQ(::stat((dir_ / "m.txt").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640u);
}

TEST_F(FileUtil, UncommittedOutputLeavesNothing) {
  write(dir_ / "out.bin", "earlier");
  {
    AtomicOutput out(dir_ / "out.bin");
    std::ofstream(out.temp_path(), std::ios::binary) << "half";
  }
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"out.bin"}));
  EXPECT_EQ(slurp(dir_ / "out.bin"), "earlier");
}

// Companion files: the second failing leaves the first's earlier good file as it was, and
// no temporary behind.
TEST_F(FileUtil, GroupWhoseSecondFileFailsKeepsTheEarlierFirstFile) {
  write(dir_ / "hero.ply", "earlier hero");
  try {
    OutputGroup group;
    write_file_atomically(dir_ / "hero.ply", std::string("new hero"));
    write_file_atomically(dir_ / "missing" / "x.vdb", std::string("level set"));
    group.commit();
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("x.vdb"));
  }
  EXPECT_EQ(slurp(dir_ / "hero.ply"), "earlier hero");
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"hero.ply"}));
}

TEST_F(FileUtil, GroupFilesAppearOnlyAtCommit) {
  write(dir_ / "f_0.png", "old 0");
  OutputGroup group;
  write_file_atomically(dir_ / "f_0.png", std::string("new 0"));
  {
    AtomicOutput out(dir_ / "f_1.png");  // as the .vdb writer uses it
    std::ofstream(out.temp_path(), std::ios::binary) << "new 1";
    out.commit();
  }
  EXPECT_EQ(slurp(dir_ / "f_0.png"), "old 0");
  EXPECT_FALSE(fs::exists(dir_ / "f_1.png"));
  const std::set<std::string> staged = entries(dir_);
  ASSERT_EQ(staged.size(), 2u);  // f_0.png and one hidden staging folder
  const std::string staging = *staged.begin();
  EXPECT_EQ(staging.rfind(".tk-", 0), 0u);
  EXPECT_TRUE(fs::is_directory(dir_ / staging));
  struct stat st {};
  ASSERT_EQ(::stat((dir_ / staging).c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0700u) << "mkdtemp: private to the user";
  group.commit();
  EXPECT_EQ(slurp(dir_ / "f_0.png"), "new 0");
  EXPECT_EQ(slurp(dir_ / "f_1.png"), "new 1");
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"f_0.png", "f_1.png"}));
}

TEST_F(FileUtil, GroupDestroyedWithoutCommitLeavesTheFolderAsItWas) {
  write(dir_ / "f_0.png", "old 0");
  {
    OutputGroup group;
    for (int i = 0; i < 5; ++i) write_file_atomically(dir_ / ("f_" + std::to_string(i) + ".png"), std::string("new"));
    OutputGroup inner;  // joins the outer group: its commit renames nothing
    write_file_atomically(dir_ / "g.png", std::string("new"));
    inner.commit();
    EXPECT_FALSE(fs::exists(dir_ / "g.png"));
  }
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"f_0.png"}));
  EXPECT_EQ(slurp(dir_ / "f_0.png"), "old 0");
}

// Once interrupted, nothing more is committed: neither a single file nor a group.
TEST_F(FileUtil, CommitAfterCancellationRenamesNothing) {
  std::atomic<bool> interrupted{false};
  set_output_cancel_flag(&interrupted);
  write(dir_ / "a.tree", "old");
  {
    OutputGroup group;
    write_file_atomically(dir_ / "b.tree", std::string("b"));
    interrupted = true;
    EXPECT_THROW(group.commit(), Cancelled);
  }
  EXPECT_THROW(write_file_atomically(dir_ / "a.tree", std::string("new")), Cancelled);
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"a.tree"}));
  EXPECT_EQ(slurp(dir_ / "a.tree"), "old");
}

// What a second Ctrl-C runs before ending the process at once.
TEST_F(FileUtil, RemoveLiveTemporariesEmptiesTemporariesAndStagingFolders) {
  fs::create_directories(dir_ / "sub");
  AtomicOutput single(dir_ / "single.tree");
  std::ofstream(single.temp_path(), std::ios::binary) << "partial";
  OutputGroup group;
  for (int i = 0; i < 300; ++i)  // more than one getdents buffer
    write_file_atomically(dir_ / "sub" / ("posed-" + std::to_string(i) + ".tree"), std::string(10, 'x'));
  ASSERT_EQ(entries(dir_ / "sub").size(), 1u);
  remove_live_temporaries();
  EXPECT_EQ(entries(dir_), (std::set<std::string>{"sub"}));
  EXPECT_TRUE(entries(dir_ / "sub").empty());
}

}  // namespace
// The byte-at-a-time CRC-32 (IEEE), the reference the sliced one must match bit for bit.
std::uint32_t reference_crc32(const std::vector<std::byte>& bytes, std::uint32_t seed = 0) {
  std::uint32_t crc = ~seed;
  for (std::byte b : bytes) {
    crc ^= static_cast<std::uint32_t>(b);
    for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
  }
  return ~crc;
}

TEST(Crc32, MatchesTheCheckValueAndTheBytewiseReferenceAtEveryLengthAndOffset) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32(std::as_bytes(std::span(check.data(), check.size()))), 0xCBF43926u);
  std::mt19937 rng(7);
  std::vector<std::byte> data(300);
  for (std::byte& b : data) b = static_cast<std::byte>(rng());
  for (std::size_t offset = 0; offset < 9; ++offset)
    for (std::size_t length = 0; offset + length <= data.size(); length += 1 + length / 4) {
      const std::vector<std::byte> part(data.begin() + std::ptrdiff_t(offset),
                                        data.begin() + std::ptrdiff_t(offset + length));
      ASSERT_EQ(crc32(std::span(part)), reference_crc32(part)) << offset << " " << length;
    }
  // Chained: the CRC of a whole equals the CRC of its tail seeded with that of its head.
  const std::span<const std::byte> all(data);
  EXPECT_EQ(crc32(all.subspan(123), crc32(all.first(123))), crc32(all));
}

}  // namespace treekit
