#pragma once
// Terminal helpers shared by the subcommands: a progress bar that draws only on a TTY, and
// Ctrl-C turned into a cancellation request.

#include <atomic>
#include <chrono>
#include <string>

#include "treekit/tree/progress.h"

namespace treekit::cli {

// Installs the signal handlers on first use; the flag is set by the first SIGINT (Ctrl-C),
// SIGTERM or SIGHUP. The work then stops at its next check by throwing Cancelled, which
// unwinds the output guards and removes their temporaries, and no output is committed
// after it (see set_output_cancel_flag). A second signal removes every temporary still
// live and ends the process at once with status 128 + the signal number, and so does a
// watchdog 0.7 s after the first signal if the process is still running then (unless it
// is renaming finished outputs into place: the work was done, and ends normally).
const std::atomic<bool>& interrupt_flag();

// Tells the watchdog that "interrupted" has been printed: the work has stopped, and the
// watchdog stands down so that the exit cleans up everything the work staged.
void interruption_reported();

// The status to exit with: `status`, unless a handler is already ending the process (a
// second signal, or the watchdog), in which case this never returns, so that the exit is
// the handler's own and not a failure it caused by removing the staged files.
int exit_status(int status);

// Installs the handlers above, and ignores SIGXFSZ so that a file size limit (ulimit -f)
// makes a write fail with an error instead of killing the process with its temporary left.
void install_signal_handlers();

// A Progress that draws "stage [#####     ] 50%" on stderr when stderr is a terminal.
class ProgressBar {
 public:
  ProgressBar();
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  const Progress* progress() const { return &progress_; }
  void finish();

 private:
  void draw(std::string_view stage, double fraction);
  Progress progress_;
  bool tty_ = false;
  bool drawn_ = false;
  std::string last_stage_;
  int last_permille_ = -1;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace treekit::cli
