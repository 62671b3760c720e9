#pragma once
// Whole-file reads and atomic writes shared by every reader and writer.

#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace treekit {

struct ReadFileOptions {
  // Files larger than this are refused before anything is allocated.
  std::size_t max_bytes = std::size_t{4} << 30;
  // When set, the file must start with these bytes; checked before the rest is read, and
  // refused with "<path>: <magic_error>".
  std::string_view magic;
  std::string magic_error = "wrong magic number";
};

// Plausible ceilings for the text formats, refused before they are read.
inline constexpr std::size_t kMaxSettingsFileBytes = std::size_t{64} << 20;  // forces, forests, species

// Only regular files are read: folders, FIFOs, sockets and devices are refused by name
// before they are opened, and again on the opened descriptor.

// Throws FileError naming the path when it cannot be read.
std::vector<std::byte> read_file_bytes(const std::filesystem::path& path,
                                       const ReadFileOptions& options = {});
std::string read_file_text(const std::filesystem::path& path, const ReadFileOptions& options = {});

// Writes to "<path>.tmp-<pid>" in the same folder, then renames over `path`, so a failure
// never leaves a partial file. Throws FileError naming the path.
void write_file_atomically(const std::filesystem::path& path, std::span<const std::byte> bytes);
void write_file_atomically(const std::filesystem::path& path, std::string_view text);

// An output file that appears only when committed: write to `temp_path()`, then
// `commit()`; if destroyed without commit (an exception, Ctrl-C) the temporary is removed.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path final_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& final_path() const { return final_; }
  void commit();

 private:
  std::filesystem::path final_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

// CRC-32 (IEEE 802.3 polynomial), as zlib computes it.
std::uint32_t crc32(std::span<const std::byte> bytes, std::uint32_t seed = 0);

}  // namespace treekit
