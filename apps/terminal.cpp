#include "terminal.h"

#include <csignal>
#include <cstdio>

#include <unistd.h>

#include "treekit/tree/file_util.h"

namespace treekit::cli {
namespace {
std::atomic<bool> g_interrupted{false};

// Async-signal-safe: an atomic exchange, unlink/rmdir of the registered temporaries, write
// and _exit.
extern "C" void on_signal(int sig) {
  if (!g_interrupted.exchange(true)) return;
  remove_live_temporaries();
  static const char message[] = "treekit: interrupted again; stopped at once, no output was written\n";
  const ssize_t ignored = ::write(STDERR_FILENO, message, sizeof message - 1);
  (void)ignored;
  ::_exit(128 + sig);
}
}  // namespace

const std::atomic<bool>& interrupt_flag() {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction old {};
      sigaction(sig, nullptr, &old);
      if (old.sa_handler != SIG_IGN) sigaction(sig, &sa, nullptr);  // nohup and `&` stay as they are
    }
    std::signal(SIGXFSZ, SIG_IGN);
    set_output_cancel_flag(&g_interrupted);
    return true;
  }();
  (void)installed;
  return g_interrupted;
}

void install_signal_handlers() { (void)interrupt_flag(); }

ProgressBar::ProgressBar() : tty_(::isatty(STDERR_FILENO) != 0) {
  progress_.cancel = &interrupt_flag();
  progress_.report = [this](std::string_view stage, double fraction) { draw(stage, fraction); };
}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::draw(std::string_view stage, double fraction) {
  if (!tty_) return;
  const int permille = static_cast<int>(fraction * 1000.0);
  const auto now = std::chrono::steady_clock::now();
  const bool new_stage = stage != last_stage_;
  if (!new_stage && (permille == last_permille_ || now - last_draw_ < std::chrono::milliseconds(50)) && permille < 1000)
    return;
  if (new_stage && drawn_) std::fputc('\n', stderr);
  last_stage_ = std::string(stage);
  last_permille_ = permille;
  last_draw_ = now;
  constexpr int width = 30;
  const int filled = std::min(width, std::max(0, permille * width / 1000));
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.append(static_cast<std::size_t>(width - filled), ' ');
  std::fprintf(stderr, "\r%-16.16s [%s] %3d%%", last_stage_.c_str(), bar.c_str(), permille / 10);
  std::fflush(stderr);
  drawn_ = true;
}

void ProgressBar::finish() {
  if (drawn_) {
    std::fputc('\n', stderr);
    drawn_ = false;
  }
}

}  // namespace treekit::cli
