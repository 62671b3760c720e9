// treekit: the command line. Each subcommand is a thin layer over a library call.
//
// This executable runs the commands that need only the tree library and hands the rest to
// treekit-full beside it, so that `treekit info` or `treekit mesh` does not pay for loading
// OpenVDB, Embree and CGAL (app.h).

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>

#include <unistd.h>

#include "app.h"

namespace {

// The folder of this executable (symlinks resolved), with a trailing slash.
std::string own_folder() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  std::string path(buf, static_cast<std::size_t>(n));
  return path.substr(0, path.rfind('/') + 1);
}

// Runs the command line in treekit-full beside this executable; returns only on failure.
int hand_over(char** argv) {
  const std::string full = own_folder() + "treekit-full";
  ::execv(full.c_str(), argv);
  std::fprintf(stderr, "treekit: error: cannot run %s: %s\n", full.c_str(), std::strerror(errno));
  return 127;
}

}  // namespace

int main(int argc, char** argv) {
  if (!treekit::cli::runs_in_light_executable(argc, argv)) return hand_over(argv);
  CLI::App app;
  treekit::cli::configure_root(app);
  treekit::cli::add_light_commands(app);
  const int status = treekit::cli::run(app, argc, argv);
  // A tree whose tubes need the exact search: treekit-full meshes it again and searches.
  return status == treekit::cli::kHandOver ? hand_over(argv) : status;
}
