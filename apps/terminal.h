#pragma once
// Terminal helpers shared by the subcommands: a progress bar that draws only on a TTY, and
// Ctrl-C turned into a cancellation request.

#include <atomic>
#include <chrono>
#include <string>

#include "treekit/progress.h"

namespace treekit::cli {

// Installs the SIGINT handler on first use; the flag is set when Ctrl-C is pressed.
const std::atomic<bool>& interrupt_flag();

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
