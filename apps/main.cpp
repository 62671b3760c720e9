// treekit: the command line. Each subcommand is a thin layer over a library call.
//
// This executable runs the commands that need only the tree library and hands the rest to
// treekit-full beside it, so that `treekit info` or `treekit mesh` does not pay for loading
// OpenVDB, Embree and CGAL (app.h).

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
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

// glibc reads its malloc tunables once, at start-up, so a command that builds trees or
// meshes (megabytes to tens of MB of fresh arrays) starts again once with malloc's chunks in
// transparent huge pages, and the heap grown 64 MB at a time (below 32 MB nothing is mapped
// apart) so that whole huge pages fit. Where a first touch of a page costs microseconds
// (virtual machines), that took `treekit mesh` of the black tupelo from 284 to 124 ms and
// `grow` from 73 to 43; with THP off it changes little. A GLIBC_TUNABLES of the user's own is
// left as it is. Only the commands that build large arrays are restarted (app.cpp), not
// species or info (which reads a .tree's summary), nor treekit-full's.
constexpr const char* kMallocTunables =
    "glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=33554432:glibc.malloc.top_pad=67108864";

void restart_with_huge_pages(int argc, char** argv) {
  if (argc < 2 || !treekit::cli::allocates_large_arrays(argv[1]) || std::getenv("GLIBC_TUNABLES") != nullptr) return;
  ::setenv("GLIBC_TUNABLES", kMallocTunables, 1);
  ::execv("/proc/self/exe", argv);
  ::unsetenv("GLIBC_TUNABLES");  // could not restart: go on as we are
}

}  // namespace

int main(int argc, char** argv) {
  if (!treekit::cli::runs_in_light_executable(argc, argv)) return hand_over(argv);
  restart_with_huge_pages(argc, argv);
  CLI::App app;
  treekit::cli::configure_root(app);
  treekit::cli::add_light_commands(app);
  const int status = treekit::cli::run(app, argc, argv);
  // A tree whose tubes need the exact search: treekit-full meshes it again and searches.
  return status == treekit::cli::kHandOver ? hand_over(argv) : status;
}
