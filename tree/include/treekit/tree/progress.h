#pragma once
// Progress reporting and cancellation for long work (fillets, forests, animation ranges).
// Algorithms take a `Progress*` in their options; nullptr means silent and uncancellable.

#include <atomic>
#include <functional>
#include <string_view>

#include "treekit/tree/errors.h"

namespace treekit {

struct Progress {
  // Called with the stage name and the fraction done in [0, 1]; may be called from any
  // thread, but never concurrently (algorithms report from one thread).
  std::function<void(std::string_view stage, double fraction)> report;
  // Set (e.g. by a SIGINT handler) to ask the work to stop; it then throws Cancelled.
  const std::atomic<bool>* cancel = nullptr;
};

inline void report_progress(const Progress* p, std::string_view stage, double fraction) {
  if (p && p->report) p->report(stage, fraction);
}

inline bool cancel_requested(const Progress* p) { return p && p->cancel && p->cancel->load(std::memory_order_relaxed); }

// Throws Cancelled when cancellation was requested.
inline void throw_if_cancelled(const Progress* p) {
  if (cancel_requested(p)) throw Cancelled();
}

}  // namespace treekit
