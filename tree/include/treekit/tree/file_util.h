#pragma once
// Whole-file reads and atomic writes shared by every reader and writer.
//
// Every output is first written to a temporary file in the folder of the final file, then
// renamed over it, so a failure never leaves a partial file and never changes an earlier
// good one. Temporaries are created exclusively (O_CREAT | O_EXCL | O_NOFOLLOW) under
// unpredictable names (".tk-" and 12 random hex digits, whatever the final name), so a file
// or symlink planted in the folder is never written through or truncated, and a final name
// of up to NAME_MAX bytes can be written. The rename replaces a symlink at the final path
// rather than writing to its target.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "treekit/tree/progress.h"

namespace treekit {

struct ReadFileOptions {
  // Files larger than this are refused before anything is allocated.
  std::size_t max_bytes = std::size_t{4} << 30;
  // When set, the file must start with these bytes; checked before the rest is read, and
  // refused with "<path>: <magic_error>".
  std::string_view magic;
  std::string magic_error = "wrong magic number";
  // Checked between 8 MB pieces of the read (Cancelled): most of the 0.35 s that a 71 MB
  // animation cache takes is first touching the buffer's pages.
  const Progress* progress = nullptr;
};

// Plausible ceilings for the text formats, refused before they are read.
inline constexpr std::size_t kMaxSettingsFileBytes = std::size_t{64} << 20;  // forces, forests, species

// Only regular files are read: folders, FIFOs, sockets and devices are refused by name
// before they are opened, and again on the opened descriptor.

// Throws FileError naming the path when it cannot be read.
std::vector<std::byte> read_file_bytes(const std::filesystem::path& path, const ReadFileOptions& options = {});
std::string read_file_text(const std::filesystem::path& path, const ReadFileOptions& options = {});

// A file mapped read-only after the same checks (regular file, magic, size limit), for a
// reader that decodes it at once (tree files): no copy, no page fault per page. The bytes
// live as long as the object. Like any mapping, a file that another process truncates while
// it is read ends the process with SIGBUS; read_file_bytes says "the file shrank" instead.
class MappedFile {
 public:
  explicit MappedFile(const std::filesystem::path& path, const ReadFileOptions& options = {});
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  std::span<const std::byte> bytes() const { return {data_, size_}; }

 private:
  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
};

// Writes to a fresh temporary in the same folder, then renames over `path` (inside an
// OutputGroup, the rename waits for the group's commit). Throws FileError naming the path.
void write_file_atomically(const std::filesystem::path& path, std::span<const std::byte> bytes);
void write_file_atomically(const std::filesystem::path& path, std::string_view text);
// A file made by `produce`, which hands its bytes to the sink piece by piece, in order: for
// a writer that streams arrays it holds or converts on the way, with no copy of the file.
using ByteSink = std::function<void(std::span<const std::byte>)>;
void write_file_atomically(const std::filesystem::path& path, const std::function<void(const ByteSink&)>& produce);

class OutputGroup;

// An output file that appears only when committed: write to `temp_path()` (created empty,
// mode 0666 & ~umask, when the AtomicOutput is made), then `commit()`; if destroyed without
// commit (an exception, Ctrl-C) the temporary is removed.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path final_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& final_path() const { return final_; }
  // Renames the temporary over the final path, or hands it to the OutputGroup that was
  // current when this output was made. Throws Cancelled, renaming nothing, once the flag
  // given to set_output_cancel_flag is set.
  void commit();

 private:
  friend void write_file_atomically(const std::filesystem::path&, const std::function<void(const ByteSink&)>&);
  AtomicOutput(std::filesystem::path final_path, bool keep_open);
  std::filesystem::path final_;
  std::filesystem::path temp_;
  OutputGroup* group_ = nullptr;
  int fd_ = -1;         // the temporary, kept open for write_file_atomically
  int live_slot_ = -1;  // in the registry remove_live_temporaries() empties
  bool committed_ = false;
};

// Several outputs that appear together or not at all. While a group is alive on a thread,
// every AtomicOutput made on that thread (and so every write_file_atomically) writes its
// temporary into a hidden staging folder (mkdtemp, ".tk-XXXXXX") beside its final file, and
// its commit only records it; the group's commit() then renames them all into place, in the
// order they were committed. A group destroyed without commit removes its staging folders
// and every file in them, and no final file is touched. A group made while another is
// alive on the thread joins the outer one (its commit does nothing).
class OutputGroup {
 public:
  OutputGroup();
  ~OutputGroup();
  OutputGroup(const OutputGroup&) = delete;
  OutputGroup& operator=(const OutputGroup&) = delete;

  // Throws Cancelled (renaming nothing) once the cancel flag is set; FileError when a final
  // path is a folder (checked for every file before the first rename) or a rename fails.
  void commit();

  // The group new outputs on this thread join, or nullptr.
  static OutputGroup* current();

 private:
  friend class AtomicOutput;
  // The staging folder for `final_path`'s folder, made on first use.
  std::filesystem::path staging_folder_for(const std::filesystem::path& final_path);
  void stage(std::filesystem::path temp, std::filesystem::path final_path);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  OutputGroup* outer_ = nullptr;
};

// Once `*flag` is set, commits throw Cancelled instead of renaming (nullptr: never).
void set_output_cancel_flag(const std::atomic<bool>* flag);

// Removes every temporary and staging folder not yet committed, using only
// async-signal-safe calls: for a signal handler that is about to end the process.
void remove_live_temporaries() noexcept;

// True while an OutputGroup renames its files into place (async-signal-safe): a handler
// that would end the process can wait for that instead of leaving some files renamed and
// the rest not.
bool committing_outputs() noexcept;

namespace testing {
// Replaces the random source of temporary file names (nullptr: the system's), so a test
// can make a writer meet a name that is already taken.
void set_temp_name_source(std::uint64_t (*source)());
}  // namespace testing

// CRC-32 (IEEE 802.3 polynomial), as zlib computes it.
std::uint32_t crc32(std::span<const std::byte> bytes, std::uint32_t seed = 0);

}  // namespace treekit
