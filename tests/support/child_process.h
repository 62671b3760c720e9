#pragma once
// treekit run in the background, for tests that interrupt it, and snapshots of the folder it
// writes in, to show what it left behind.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "run_cli.h"

namespace treekit::testing {

namespace fs = std::filesystem;

// Every file under `folder` (recursively) and its bytes; symlinks as "-> target".
inline std::map<std::string, std::string> snapshot(const fs::path& folder) {
  std::map<std::string, std::string> files;
  for (auto it = fs::recursive_directory_iterator(folder); it != fs::recursive_directory_iterator(); ++it) {
    const std::string name = fs::relative(it->path(), folder).string();
    if (it->is_symlink()) {
      files[name] = "-> " + fs::read_symlink(it->path()).string();
      it.disable_recursion_pending();
    } else if (it->is_directory()) {
      files[name + "/"] = "";
    } else {
      files[name] = slurp(it->path());
    }
  }
  return files;
}

// The names that differ between two snapshots ("" when none): changed, added or gone.
inline std::string changes(const std::map<std::string, std::string>& before,
                           const std::map<std::string, std::string>& after) {
  std::string out;
  for (const auto& [name, bytes] : before) {
    const auto it = after.find(name);
    if (it == after.end())
      out += " gone:" + name;
    else if (it->second != bytes)
      out += " changed:" + name;
  }
  for (const auto& [name, bytes] : after)
    if (!before.count(name)) out += " added:" + name;
  return out;
}

// Puts the regular files of `snapshot` back as they were and removes everything else.
inline void restore(const fs::path& folder, const std::map<std::string, std::string>& snapshot) {
  for (const auto& e : fs::directory_iterator(folder))
    if (!snapshot.count(e.path().filename().string())) fs::remove_all(e.path());
  for (const auto& [name, bytes] : snapshot) {
    fs::remove(folder / name);
    std::ofstream(folder / name, std::ios::binary) << bytes;
  }
}

inline std::size_t regular_files_under(const fs::path& folder) {
  std::size_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(folder, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    n += it->is_regular_file(ec);
  return n;
}

// treekit started in the background, its stderr in a file.
class Child {
 public:
  Child(const std::vector<std::string>& args, const fs::path& err) : err_(err) {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int null = ::open("/dev/null", O_RDWR);
      ::dup2(null, 0);
      ::dup2(null, 1);
      ::dup2(e, 2);
      std::vector<char*> argv{const_cast<char*>(TREEKIT_CLI)};
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      ::execv(TREEKIT_CLI, argv.data());
      ::_exit(127);
    }
  }
  ~Child() {
    if (pid_ > 0 && !waited_) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  bool running() {
    int status = 0;
    if (waited_) return false;
    const pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      waited_ = true;
      status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return !waited_;
  }
  void signal(int sig) { ::kill(pid_, sig); }
  // Whether the process has a handler for `sig` installed (SigCgt in /proc): treekit hands
  // most commands to treekit-full, and a signal before that one's handlers are in place
  // ends it by the default action, before any work.
  bool catches(int sig) const {
    std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
    for (std::string line; std::getline(status, line);)
      if (line.rfind("SigCgt:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> (sig - 1)) & 1u;
    return false;
  }
  int wait() {
    if (!waited_) {
      int status = 0;
      ::waitpid(pid_, &status, 0);
      waited_ = true;
      status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return status_;
  }
  std::string err() const { return slurp(err_); }

 private:
  fs::path err_;
  pid_t pid_ = -1;
  bool waited_ = false;
  int status_ = -1;
};

// Whether this process runs under a tracer (scripts/reads_inside.sh runs whole suites under
// strace, which slows every file system call of treekit and of its children): time bounds
// are then not the program's.
inline bool traced() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("TracerPid:", 0) == 0) return std::stol(line.substr(10)) != 0;
  return false;
}

// Waits until `condition` holds while the child runs; false when the child ended first.
template <class F>
bool when(Child& child, F condition, std::chrono::seconds limit = std::chrono::seconds(60)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return child.running();
    if (!child.running()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

}  // namespace treekit::testing
