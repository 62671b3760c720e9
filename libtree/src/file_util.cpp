#include "treekit/file_util.h"

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "treekit/errors.h"

namespace treekit {
namespace fs = std::filesystem;

namespace {
std::string errno_text() { return std::strerror(errno); }

fs::path temporary_sibling(const fs::path& path) {
  fs::path tmp = path;
  tmp += ".tmp-" + std::to_string(::getpid());
  return tmp;
}
}  // namespace

std::vector<std::byte> read_file_bytes(const fs::path& path, const ReadFileOptions& options) {
  // Only regular files: a FIFO or a device would block or never end, a folder has no bytes.
  // Checked by name first, then on the opened descriptor (the name may have been swapped).
  const std::string name = path.string();
  const auto kind_problem = [](mode_t mode) -> const char* {
    if (S_ISDIR(mode)) return "is a folder, not a file";
    if (S_ISFIFO(mode)) return "is a pipe (FIFO), not a regular file";
    if (S_ISSOCK(mode)) return "is a socket, not a regular file";
    if (S_ISCHR(mode) || S_ISBLK(mode)) return "is a device, not a regular file";
    if (!S_ISREG(mode)) return "is not a regular file";
    return nullptr;
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw FileError(name + ": cannot open (" + errno_text() + ")");
  if (const char* problem = kind_problem(st.st_mode)) throw FileError(name + ": " + problem);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) throw FileError(name + ": cannot open (" + errno_text() + ")");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::fstat(fd, &st) != 0) throw FileError(name + ": cannot determine the file size (" + errno_text() + ")");
  if (const char* problem = kind_problem(st.st_mode)) throw FileError(name + ": " + problem);
  const auto size = static_cast<std::uint64_t>(st.st_size);
  const auto read_exact = [&](std::byte* out, std::size_t n, std::uint64_t at) {
    std::size_t done = 0;
    while (done < n) {
      const ssize_t got = ::pread(fd, out + done, n - done, static_cast<off_t>(at + done));
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw FileError(name + ": read failed (" + errno_text() + ")");
      if (got == 0) throw FileError(name + ": read failed (the file shrank while it was read)");
      done += static_cast<std::size_t>(got);
    }
  };
  // A foreign file is named as such before its size matters or a byte more is read.
  if (!options.magic.empty()) {
    std::vector<std::byte> head(options.magic.size());
    if (size < head.size()) throw FileError(name + ": " + options.magic_error);
    read_exact(head.data(), head.size(), 0);
    if (std::memcmp(head.data(), options.magic.data(), head.size()) != 0)
      throw FileError(name + ": " + options.magic_error);
  }
  if (size > options.max_bytes)
    throw FileError(name + ": " + std::to_string(size) + " bytes is larger than the " +
                    std::to_string(options.max_bytes) + " bytes accepted");
  std::vector<std::byte> bytes(static_cast<std::size_t>(size));
  if (size > 0) read_exact(bytes.data(), bytes.size(), 0);
  return bytes;
}

std::string read_file_text(const fs::path& path, const ReadFileOptions& options) {
  const auto bytes = read_file_bytes(path, options);
  return std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

void write_file_atomically(const fs::path& path, std::span<const std::byte> bytes) {
  AtomicOutput out(path);
  {
    std::ofstream file(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!file) throw FileError(path.string() + ": cannot create (" + errno_text() + ")");
    file.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    file.flush();
    if (!file) throw FileError(path.string() + ": write failed (" + errno_text() + ")");
  }
  out.commit();
}

void write_file_atomically(const fs::path& path, std::string_view text) {
  write_file_atomically(path, std::as_bytes(std::span<const char>(text.data(), text.size())));
}

AtomicOutput::AtomicOutput(fs::path final_path)
    : final_(std::move(final_path)), temp_(temporary_sibling(final_)) {}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicOutput::commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) throw FileError(final_.string() + ": nothing was written");
  fs::rename(temp_, final_, ec);
  if (ec) throw FileError(final_.string() + ": cannot move the finished file into place (" + ec.message() + ")");
  committed_ = true;
}

std::uint32_t crc32(std::span<const std::byte> bytes, std::uint32_t seed) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t crc = ~seed;
  for (std::byte b : bytes) crc = table[(crc ^ static_cast<std::uint32_t>(b)) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

}  // namespace treekit
