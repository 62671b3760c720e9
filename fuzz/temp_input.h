#pragma once
// The mesh and skin readers take a path: each input goes to one temporary file per process
// (named by the process id, so parallel jobs do not share it), removed at exit. The folder is
// $TMPDIR when set, else /dev/shm when there is one (writing each input to a disk-backed /tmp
// costs several times the parse), else the system's temporary folder.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>

#include <unistd.h>

class TempInput {
 public:
  explicit TempInput(std::string_view extension)
      : path_(folder() / ("treekit_fuzz_" + std::to_string(::getpid()) + std::string(extension))) {}
  ~TempInput() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  TempInput(const TempInput&) = delete;
  TempInput& operator=(const TempInput&) = delete;

  // Replaces the file's contents with `data`.
  const std::filesystem::path& write(const std::uint8_t* data, std::size_t size) {
    std::FILE* f = std::fopen(path_.c_str(), "wb");
    if (!f) __builtin_trap();
    if (size && std::fwrite(data, 1, size, f) != size) __builtin_trap();
    if (std::fclose(f) != 0) __builtin_trap();
    return path_;
  }

 private:
  static std::filesystem::path folder() {
    std::error_code ec;
    if (const char* tmpdir = std::getenv("TMPDIR"); tmpdir && *tmpdir) return tmpdir;
    if (std::filesystem::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0) return "/dev/shm";
    return std::filesystem::temp_directory_path();
  }
  std::filesystem::path path_;
};
