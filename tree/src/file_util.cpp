#include "treekit/tree/file_util.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace fs = std::filesystem;

namespace {
std::string errno_text() { return std::strerror(errno); }
std::string errno_text(int e) { return std::strerror(e); }

// --- Unpredictable names -------------------------------------------------------------

std::atomic<std::uint64_t (*)()> g_name_source{nullptr};

std::uint64_t system_random() {
  std::uint64_t v = 0;
  if (::getrandom(&v, sizeof v, 0) == static_cast<ssize_t>(sizeof v)) return v;
  std::random_device device;
  return (std::uint64_t{device()} << 32) ^ device();
}

std::string temp_name() {
  const auto source = g_name_source.load();
  const std::uint64_t v = source ? source() : system_random();
  char name[24];
  std::snprintf(name, sizeof name, ".tk-%012llx", static_cast<unsigned long long>(v & 0xFFFFFFFFFFFFull));
  return name;
}

// --- Live temporaries, for removal from a signal handler ------------------------------
//
// A fixed array: registering copies the absolute path into a free slot; the handler reads
// only slots marked live and calls only unlink, rmdir, open, getdents64 and close.

constexpr int kSlots = 64;
constexpr std::size_t kPathBytes = 4096;
struct LiveSlot {
  std::atomic<int> state{0};  // 0 free, 1 being filled, 2 live
  bool folder = false;
  char path[kPathBytes]{};
};
// constinit: zero pages of .bss, not a start-up loop that touched 256 kB in every command.
constinit LiveSlot g_live[kSlots];

int register_live(const fs::path& path, bool folder) {
  std::error_code ec;
  const std::string s = fs::absolute(path, ec).string();
  if (ec || s.size() >= kPathBytes) return -1;
  for (int i = 0; i < kSlots; ++i) {
    int expected = 0;
    if (!g_live[i].state.compare_exchange_strong(expected, 1)) continue;
    std::memcpy(g_live[i].path, s.c_str(), s.size() + 1);
    g_live[i].folder = folder;
    g_live[i].state.store(2);
    return i;
  }
  return -1;  // full: the guards' destructors still remove it on every ordinary exit
}

void unregister_live(int& slot) {
  if (slot >= 0) g_live[slot].state.store(0);
  slot = -1;
}

struct LinuxDirent64 {
  std::uint64_t d_ino;
  std::int64_t d_off;
  unsigned short d_reclen;
  unsigned char d_type;
  char d_name[1];
};

// Empties and removes a staging folder (files only: nothing else is put in one). Another
// thread may still be adding files while the handler runs, so it empties the folder again
// until rmdir succeeds.
void remove_folder_signal_safe(const char* path) noexcept {
  const int fd = ::open(path, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return;
  alignas(8) char buffer[8192];
  for (int attempt = 0; attempt < 1000; ++attempt) {
    ::lseek(fd, 0, SEEK_SET);
    for (;;) {
      const long n = ::syscall(SYS_getdents64, fd, buffer, sizeof buffer);
      if (n <= 0) break;
      for (long at = 0; at < n;) {
        const auto* d = reinterpret_cast<const LinuxDirent64*>(buffer + at);
        at += d->d_reclen;
        const char* name = d->d_name;
        if (name[0] == '.' && (name[1] == '\0' || (name[1] == '.' && name[2] == '\0'))) continue;
        ::unlinkat(fd, name, 0);
      }
    }
    if (::rmdir(path) == 0 || errno != ENOTEMPTY) break;
  }
  ::close(fd);
}

// --- Cancellation and the current group -----------------------------------------------

std::atomic<const std::atomic<bool>*> g_cancel{nullptr};
std::atomic<int> g_committing{0};  // OutputGroup commits renaming now (committing_outputs)

void throw_if_output_cancelled() {
  const std::atomic<bool>* flag = g_cancel.load();
  if (flag && flag->load()) throw Cancelled();
}

thread_local OutputGroup* t_group = nullptr;

fs::path folder_of(const fs::path& file) { return file.parent_path().empty() ? fs::path(".") : file.parent_path(); }

// Creates a new empty file in `folder` under a random name; never opens an existing one.
int create_exclusive(const fs::path& folder, const fs::path& final_path, fs::path& temp) {
  for (int attempt = 0; attempt < 64; ++attempt) {
    fs::path candidate = folder / temp_name();
    const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
    if (fd >= 0) {
      temp = std::move(candidate);
      return fd;
    }
    if (errno != EEXIST)
      throw FileError(final_path.string() + ": cannot create a temporary file in '" + folder.string() + "' (" +
                      errno_text() + ")");
  }
  throw FileError(final_path.string() + ": cannot create a temporary file in '" + folder.string() +
                  "' (every name tried is taken)");
}

bool write_all(int fd, const std::byte* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}
}  // namespace

namespace {

// A regular file opened for reading after the checks every reader makes: only regular files
// (a FIFO or a device would block or never end, a folder has no bytes), checked by name
// first, then on the opened descriptor (the name may have been swapped); a foreign file
// named as such before its size matters or a byte more is read; the size limit.
struct CheckedFile {
  int fd = -1;
  std::uint64_t size = 0;
  std::string name;
  ~CheckedFile() {
    if (fd >= 0) ::close(fd);
  }
  void read_exact(std::byte* out, std::size_t n, std::uint64_t at) const {
    std::size_t done = 0;
    while (done < n) {
      const ssize_t got = ::pread(fd, out + done, n - done, static_cast<off_t>(at + done));
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw FileError(name + ": read failed (" + errno_text() + ")");
      if (got == 0) throw FileError(name + ": read failed (the file shrank while it was read)");
      done += static_cast<std::size_t>(got);
    }
  }
};

void open_checked(const fs::path& path, const ReadFileOptions& options, CheckedFile& file) {
  file.name = path.string();
  const std::string& name = file.name;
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
  file.fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (file.fd < 0) throw FileError(name + ": cannot open (" + errno_text() + ")");
  if (::fstat(file.fd, &st) != 0) throw FileError(name + ": cannot determine the file size (" + errno_text() + ")");
  if (const char* problem = kind_problem(st.st_mode)) throw FileError(name + ": " + problem);
  file.size = static_cast<std::uint64_t>(st.st_size);
  if (!options.magic.empty()) {
    std::vector<std::byte> head(options.magic.size());
    if (file.size < head.size()) throw FileError(name + ": " + options.magic_error);
    file.read_exact(head.data(), head.size(), 0);
    if (std::memcmp(head.data(), options.magic.data(), head.size()) != 0)
      throw FileError(name + ": " + options.magic_error);
  }
  if (file.size > options.max_bytes)
    throw FileError(name + ": " + std::to_string(file.size) + " bytes is larger than the " +
                    std::to_string(options.max_bytes) + " bytes accepted");
}

}  // namespace

std::vector<std::byte> read_file_bytes(const fs::path& path, const ReadFileOptions& options) {
  CheckedFile file;
  open_checked(path, options, file);
  // Each piece allocated as it is read, so that the pages are touched between checks.
  constexpr std::size_t kPiece = std::size_t{8} << 20;
  std::vector<std::byte> bytes;
  bytes.reserve(static_cast<std::size_t>(file.size));
  while (bytes.size() < file.size) {
    throw_if_cancelled(options.progress);
    const std::size_t at = bytes.size(), n = static_cast<std::size_t>(std::min<std::uint64_t>(kPiece, file.size - at));
    bytes.resize(at + n);
    file.read_exact(bytes.data() + at, n, at);
  }
  return bytes;
}

MappedFile::MappedFile(const fs::path& path, const ReadFileOptions& options) {
  CheckedFile file;
  open_checked(path, options, file);
  size_ = static_cast<std::size_t>(file.size);
  if (size_ == 0) return;
  // Populated at once: the pages are in the page cache, and mapping them in one call costs
  // far less than a fault each (4 ms of the 8 that read_file_bytes took for a 1.8 MB tree).
  void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, file.fd, 0);
  if (p == MAP_FAILED) throw FileError(file.name + ": cannot map the file (" + errno_text() + ")");
  data_ = static_cast<const std::byte*>(p);
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(const_cast<std::byte*>(data_), size_);
}

std::string read_file_text(const fs::path& path, const ReadFileOptions& options) {
  const auto bytes = read_file_bytes(path, options);
  return std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

void write_file_atomically(const fs::path& path, const std::function<void(const ByteSink&)>& produce) {
  AtomicOutput out(path, true);
  // In pieces of at most 8 MB, the cancel flag checked between them: a 70 MB write took
  // 0.5 s on a loaded machine.
  constexpr std::size_t kPiece = std::size_t{8} << 20;
  produce([&](std::span<const std::byte> bytes) {
    for (std::size_t at = 0; at < bytes.size(); at += kPiece) {
      throw_if_output_cancelled();
      if (!write_all(out.fd_, bytes.data() + at, std::min(kPiece, bytes.size() - at)))
        throw FileError(path.string() + ": write failed (" + errno_text() + ")");
    }
  });
  out.commit();
}

void write_file_atomically(const fs::path& path, std::span<const std::byte> bytes) {
  write_file_atomically(path, [&](const ByteSink& write) { write(bytes); });
}

void write_file_atomically(const fs::path& path, std::string_view text) {
  write_file_atomically(path, std::as_bytes(std::span<const char>(text.data(), text.size())));
}

AtomicOutput::AtomicOutput(fs::path final_path) : AtomicOutput(std::move(final_path), false) {}

AtomicOutput::AtomicOutput(fs::path final_path, bool keep_open)
    : final_(std::move(final_path)), group_(OutputGroup::current()) {
  if (final_.filename().empty() || final_.filename() == "." || final_.filename() == "..")
    throw FileError(final_.string() + ": not a file name");
  const fs::path folder = group_ ? group_->staging_folder_for(final_) : folder_of(final_);
  fd_ = create_exclusive(folder, final_, temp_);
  if (!group_) live_slot_ = register_live(temp_, false);
  if (!keep_open) {
    ::close(fd_);  // written by whoever opens temp_path(); thousands may be pending at once
    fd_ = -1;
  }
}

AtomicOutput::~AtomicOutput() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(temp_.c_str());
  unregister_live(live_slot_);
}

void AtomicOutput::commit() {
  if (committed_) return;
  if (fd_ >= 0) {
    const int r = ::close(fd_);
    fd_ = -1;
    if (r != 0) throw FileError(final_.string() + ": write failed (" + errno_text() + ")");
  }
  throw_if_output_cancelled();
  struct stat st {};
  if (::lstat(temp_.c_str(), &st) != 0) throw FileError(final_.string() + ": nothing was written");
  if (group_) {
    group_->stage(temp_, final_);
  } else if (::rename(temp_.c_str(), final_.c_str()) != 0) {
    throw FileError(final_.string() + ": cannot move the finished file into place (" + errno_text() + ")");
  }
  committed_ = true;
  unregister_live(live_slot_);
}

struct OutputGroup::Impl {
  struct Folder {
    fs::path key;      // the final folder, absolute and normalised
    fs::path staging;  // the staging folder in it
    int slot = -1;
  };
  std::vector<Folder> folders;
  std::vector<std::pair<fs::path, fs::path>> staged;  // temporary, final

  void remove_staging() {
    for (Folder& f : folders) {
      std::error_code ec;
      fs::remove_all(f.staging, ec);
      unregister_live(f.slot);
    }
    folders.clear();
    staged.clear();
  }
};

OutputGroup::OutputGroup() : impl_(std::make_unique<Impl>()), outer_(t_group) {
  if (!outer_) t_group = this;
}

OutputGroup::~OutputGroup() {
  if (outer_) return;
  t_group = nullptr;
  impl_->remove_staging();
}

OutputGroup* OutputGroup::current() { return t_group; }

fs::path OutputGroup::staging_folder_for(const fs::path& final_path) {
  const fs::path folder = folder_of(final_path);
  std::error_code ec;
  fs::path key = fs::absolute(folder, ec).lexically_normal();
  if (ec) key = folder.lexically_normal();
  for (const Impl::Folder& f : impl_->folders) {
    if (f.key == key) return f.staging;
    if (fs::absolute(f.staging, ec).lexically_normal() == key) return f.staging;  // a temporary's own folder
  }
  std::string pattern = (folder / ".tk-XXXXXX").string();
  if (::mkdtemp(pattern.data()) == nullptr)
    throw FileError(final_path.string() + ": cannot create a staging folder in '" + folder.string() + "' (" +
                    errno_text() + ")");
  Impl::Folder f{key, fs::path(pattern), -1};
  f.slot = register_live(f.staging, true);
  impl_->folders.push_back(std::move(f));
  return impl_->folders.back().staging;
}

void OutputGroup::stage(fs::path temp, fs::path final_path) {
  impl_->staged.emplace_back(std::move(temp), std::move(final_path));
}

void OutputGroup::commit() {
  if (outer_) return;
  throw_if_output_cancelled();
  std::error_code ec;
  for (const auto& [temp, final_path] : impl_->staged)
    if (fs::is_directory(final_path, ec)) throw FileError(final_path.string() + ": is a folder");
  struct Committing {
    Committing() { ++g_committing; }
    ~Committing() { --g_committing; }
  } committing;
  for (const auto& [temp, final_path] : impl_->staged)
    if (::rename(temp.c_str(), final_path.c_str()) != 0) {
      const int e = errno;
      throw FileError(final_path.string() + ": cannot move the finished file into place (" + errno_text(e) + ")");
    }
  impl_->remove_staging();
}

void set_output_cancel_flag(const std::atomic<bool>* flag) { g_cancel.store(flag); }

bool committing_outputs() noexcept { return g_committing.load() > 0; }

void remove_live_temporaries() noexcept {
  for (LiveSlot& slot : g_live) {
    if (slot.state.load() != 2) continue;
    if (slot.folder)
      remove_folder_signal_safe(slot.path);
    else
      ::unlink(slot.path);
  }
}

namespace testing {
void set_temp_name_source(std::uint64_t (*source)()) { g_name_source.store(source); }
}  // namespace testing

std::uint32_t crc32(std::span<const std::byte> bytes, std::uint32_t seed) {
  // Slicing by eight (Intel's method): eight table look-ups per 8 bytes instead of eight
  // dependent byte steps; table[k][b] is the CRC of byte b followed by k zero bytes.
  static const auto table = [] {
    std::array<std::array<std::uint32_t, 256>, 8> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[0][i] = c;
    }
    for (std::uint32_t i = 0; i < 256; ++i)
      for (std::size_t k = 1; k < 8; ++k) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xFFu];
    return t;
  }();
  std::uint32_t crc = ~seed;
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  std::size_t n = bytes.size();
  static_assert(std::endian::native == std::endian::little, "crc32 slicing assumes a little-endian host");
  for (; n >= 8; n -= 8, p += 8) {
    std::uint32_t lo, hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;
    crc = table[7][lo & 0xFFu] ^ table[6][(lo >> 8) & 0xFFu] ^ table[5][(lo >> 16) & 0xFFu] ^ table[4][lo >> 24] ^
          table[3][hi & 0xFFu] ^ table[2][(hi >> 8) & 0xFFu] ^ table[1][(hi >> 16) & 0xFFu] ^ table[0][hi >> 24];
  }
  for (; n > 0; --n, ++p) crc = table[0][(crc ^ *p) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

}  // namespace treekit
