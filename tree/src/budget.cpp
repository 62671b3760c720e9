#include "treekit/tree/budget.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include <sys/resource.h>
#include <unistd.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

std::uint64_t cgroup_limit() {
  std::ifstream in("/sys/fs/cgroup/memory.max");
  std::string text;
  if (!(in >> text) || text == "max") return 0;
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  return ec == std::errc() ? v : 0;
}

MemoryBudget compute_budget() {
  if (const char* env = std::getenv("TREEKIT_MEMORY_BUDGET")) {
    std::uint64_t v = 0;
    const std::string_view s(env);
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec == std::errc() && end == s.data() + s.size() && v > 0) return {v, "TREEKIT_MEMORY_BUDGET"};
  }
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  std::uint64_t limit = pages > 0 && page > 0 ? std::uint64_t(pages) * std::uint64_t(page) : std::uint64_t{8} << 30;
  std::string what = "physical memory";
  if (struct rlimit rl{}; ::getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < limit) {
    limit = rl.rlim_cur;
    what = "address-space limit (ulimit -v)";
  }
  if (const std::uint64_t cg = cgroup_limit(); cg > 0 && cg < limit) {
    limit = cg;
    what = "cgroup memory limit";
  }
  return {limit / 2, "half of the " + format_bytes(double(limit)) + " " + what};
}

}  // namespace

const MemoryBudget& memory_budget() {
  static const MemoryBudget budget = compute_budget();
  return budget;
}

namespace {

std::uint64_t read_peak_resident_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) {
      std::uint64_t kib = 0;
      const char* first = line.c_str() + 6;
      while (*first == ' ' || *first == '\t') ++first;
      if (std::from_chars(first, line.c_str() + line.size(), kib).ec == std::errc()) return kib * 1024;
    }
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) == 0 && usage.ru_maxrss > 0) return std::uint64_t(usage.ru_maxrss) * 1024;
  return 0;
}

}  // namespace

std::uint64_t peak_resident_bytes() {
  // Linux updates the mark it reports lazily (the current size when it is higher, the
  // stored mark otherwise, and the stored mark is not raised on every change), so a
  // later read can be lower than an earlier one: keep the highest seen.
  static std::atomic<std::uint64_t> highest{0};
  const std::uint64_t now = read_peak_resident_bytes();
  std::uint64_t seen = highest.load();
  while (now > seen && !highest.compare_exchange_weak(seen, now)) {
  }
  return std::max(now, seen);
}

std::string format_bytes(double bytes) {
  char buf[64];
  if (!std::isfinite(bytes)) return "an unbounded amount";
  if (bytes >= 1024.0 * 1024 * 1024 * 1024)
    std::snprintf(buf, sizeof buf, "%.3g TiB", bytes / (1024.0 * 1024 * 1024 * 1024));
  else if (bytes >= 1024.0 * 1024 * 1024)
    std::snprintf(buf, sizeof buf, "%.3g GiB", bytes / (1024.0 * 1024 * 1024));
  else if (bytes >= 1024.0 * 1024)
    std::snprintf(buf, sizeof buf, "%.3g MiB", bytes / (1024.0 * 1024));
  else
    std::snprintf(buf, sizeof buf, "%.0f bytes", bytes);
  return buf;
}

void check_memory_budget(double bytes, std::string_view what) {
  const MemoryBudget& b = memory_budget();
  if (std::isfinite(bytes) && bytes <= double(b.bytes)) return;
  throw InvalidParameter(std::string(what) + ": needs about " + format_bytes(bytes) + ", more than the " +
                         format_bytes(double(b.bytes)) + " budget (" + b.source + ")");
}

}  // namespace treekit
