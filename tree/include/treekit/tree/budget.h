#pragma once
// Work refused up front: an estimate of the memory a command needs, checked against a fixed
// budget before the work starts, so a request that cannot finish fails at once with the
// figures instead of ending in "out of memory" or a killed process.

#include <cstdint>
#include <string>
#include <string_view>

namespace treekit {

struct MemoryBudget {
  std::uint64_t bytes = 0;
  std::string source;  // where the figure comes from, e.g. "half of the 16 GiB of physical memory"
};

// Half of the smallest of physical memory, RLIMIT_AS and the cgroup's memory.max (when set).
// Computed once. TREEKIT_MEMORY_BUDGET (bytes) overrides it, for tests and small machines.
const MemoryBudget& memory_budget();

// The process's peak resident memory so far, bytes (Linux VmHWM, else getrusage's
// ru_maxrss; 0 where neither can be read), never less than an earlier call returned.
std::uint64_t peak_resident_bytes();

// "1.5 GiB", "512 MiB", "300 bytes".
std::string format_bytes(double bytes);

// Throws InvalidParameter "<what>: needs about X, more than the Y budget (<source>)" when
// `bytes` exceeds the budget (or is not finite).
void check_memory_budget(double bytes, std::string_view what);

}  // namespace treekit
