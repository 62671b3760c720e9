#include "treekit/file_util.h"

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <system_error>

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
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw FileError(path.string() + ": is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path.string() + ": cannot open (" + errno_text() + ")");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw FileError(path.string() + ": cannot determine the file size");
  if (static_cast<std::uint64_t>(size) > options.max_bytes)
    throw FileError(path.string() + ": " + std::to_string(size) + " bytes is larger than the " +
                    std::to_string(options.max_bytes) + " bytes accepted");
  in.seekg(0, std::ios::beg);
  std::vector<std::byte> bytes(static_cast<std::size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw FileError(path.string() + ": read failed (" + errno_text() + ")");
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
