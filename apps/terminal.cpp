#include "terminal.h"

#include <csignal>
#include <cstdio>
#include <ctime>

#include <unistd.h>

#include "treekit/tree/file_util.h"

namespace treekit::cli {
namespace {
std::atomic<bool> g_interrupted{false};
std::atomic<bool> g_reported{false};
volatile std::sig_atomic_t g_first_signal = 0;
// Set by a handler that is ending the process, before it starts removing temporaries: from
// then on the work may fail on files pulled from under it, and no other thread may exit
// with that failure before the handler's own _exit.
volatile std::sig_atomic_t g_stopping_at_once = 0;
// Made before the handlers are installed and only armed by them: timer_settime is
// async-signal-safe, timer_create is not.
timer_t g_watchdog{};
bool g_have_watchdog = false;

// How long the first signal waits for the work to reach its next check. Checks are at most
// a few tenths of a second apart; the rest of the second is for unwinding and exiting.
constexpr long kWatchdogNanoseconds = 700'000'000;

void arm_watchdog(long nanoseconds) {
  if (!g_have_watchdog) return;
  itimerspec when{};
  when.it_value.tv_sec = nanoseconds / 1'000'000'000;
  when.it_value.tv_nsec = nanoseconds % 1'000'000'000;
  ::timer_settime(g_watchdog, 0, &when, nullptr);
}

template <std::size_t N>
void write_stderr(const char (&message)[N]) {
  const ssize_t ignored = ::write(STDERR_FILENO, message, N - 1);
  (void)ignored;
}

// Async-signal-safe: an atomic exchange, timer_settime, unlink/rmdir of the registered
// temporaries, write and _exit.
extern "C" void on_signal(int sig) {
  if (!g_interrupted.exchange(true)) {
    g_first_signal = sig;
    arm_watchdog(kWatchdogNanoseconds);
    return;
  }
  g_stopping_at_once = 1;
  remove_live_temporaries();
  write_stderr("treekit: interrupted again; stopped at once, no output was written\n");
  ::_exit(128 + sig);
}

// The first signal's deadline: work that has not stopped by then (inside a library call
// that cannot be interrupted, such as OpenVDB's volumeToMesh) ends as a second signal would
// end it. Outputs already being renamed into place mean the work was done before the
// signal: the watchdog stands down so that they all appear and the command ends normally.
// Once "interrupted" is printed the work has stopped and the exit is under way: cutting it
// short would skip the cleanup of what worker threads wrote last into a staging folder.
extern "C" void on_watchdog(int) {
  if (!g_interrupted.load() || committing_outputs() || g_reported.load()) return;
  g_stopping_at_once = 1;
  remove_live_temporaries();
  write_stderr(
      "treekit: interrupted; the current stage did not stop within 0.7 s, stopped at once, no output was written\n");
  ::_exit(128 + g_first_signal);
}
}  // namespace

const std::atomic<bool>& interrupt_flag() {
  static const bool installed = [] {
    sigevent alarm{};
    alarm.sigev_notify = SIGEV_SIGNAL;
    alarm.sigev_signo = SIGALRM;
    g_have_watchdog = ::timer_create(CLOCK_MONOTONIC, &alarm, &g_watchdog) == 0;
    struct sigaction watchdog {};
    watchdog.sa_handler = on_watchdog;
    watchdog.sa_flags = SA_RESTART;  // when it stands down, the interrupted calls go on
    sigemptyset(&watchdog.sa_mask);
    sigaction(SIGALRM, &watchdog, nullptr);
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

void interruption_reported() { g_reported = true; }

int exit_status(int status) {
  while (g_stopping_at_once != 0) ::pause();  // the handler's _exit ends every thread
  return status;
}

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
