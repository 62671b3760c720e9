#include "output_guard.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "treekit/tree/errors.h"
#include "treekit/tree/forest.h"

namespace treekit::cli {
namespace fs = std::filesystem;

namespace {

struct Identity {
  fs::path key;  // the directory entry the path names, with folders and symlinks resolved
  std::optional<std::pair<dev_t, ino_t>> inode;  // when the file exists
};

class Resolver {
 public:
  // Writing `path` replaces the directory entry key(path): its folder resolved, and its last
  // component resolved too when it is a symlink (an input read through a link).
  Identity identify(const fs::path& path) {
    Identity id;
    std::error_code ec;
    const fs::path absolute = fs::absolute(path, ec).lexically_normal();
    const fs::path name = absolute.filename();
    id.key = folder(absolute.parent_path()) / name;
    struct stat st {};
    if (::lstat(id.key.c_str(), &st) != 0) return id;
    if (S_ISLNK(st.st_mode)) {
      const fs::path resolved = fs::weakly_canonical(id.key, ec);
      if (!ec) id.key = resolved;
      if (::stat(id.key.c_str(), &st) != 0) return id;
    }
    id.inode = std::make_pair(st.st_dev, st.st_ino);
    return id;
  }

 private:
  const fs::path& folder(const fs::path& absolute) {
    auto it = folders_.find(absolute);
    if (it != folders_.end()) return it->second;
    std::error_code ec;
    fs::path resolved = fs::weakly_canonical(absolute, ec);
    if (ec) resolved = absolute;
    return folders_.emplace(absolute, std::move(resolved)).first->second;
  }
  std::map<fs::path, fs::path> folders_;  // many outputs share a folder
};

std::string describe(const NamedPath& p) { return p.role + " " + p.path.string(); }

}  // namespace

void refuse_output_over_input(std::string_view command, const std::vector<NamedPath>& inputs,
                              const std::vector<NamedPath>& outputs) {
  Resolver resolver;
  // Looked up, not compared pair by pair: a forest of 3000 trees posed beside its 3000
  // posed trees made 9M path comparisons (0.4 s before Ctrl-C could stop anything). Each
  // map keeps the first input of a key, so the message names the same input as before.
  std::map<fs::path, std::size_t> input_by_key;
  std::map<std::pair<dev_t, ino_t>, std::size_t> input_by_inode;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (inputs[i].path.empty()) continue;
    const Identity id = resolver.identify(inputs[i].path);
    input_by_key.emplace(id.key, i);
    if (id.inode) input_by_inode.emplace(*id.inode, i);
  }
  std::map<fs::path, const NamedPath*> written;
  for (const NamedPath& out : outputs) {
    if (out.path.empty()) continue;
    const Identity id = resolver.identify(out.path);
    std::size_t same = inputs.size();
    if (const auto it = input_by_key.find(id.key); it != input_by_key.end()) same = it->second;
    if (id.inode)
      if (const auto it = input_by_inode.find(*id.inode); it != input_by_inode.end()) same = std::min(same, it->second);
    if (same < inputs.size())
      throw InvalidParameter(std::string(command) + ": " + describe(out) + " is the same file as the " +
                             describe(inputs[same]) + "; the output would replace it (write to another name)");
    const auto [it, inserted] = written.emplace(id.key, &out);
    if (!inserted)
      throw InvalidParameter(std::string(command) + ": " + describe(out) + " is the same file as " +
                             describe(*it->second) + "; one output would replace the other");
  }
}

std::vector<NamedPath> forest_members(const fs::path& path) {
  std::vector<NamedPath> members;
  if (!is_forest_path(path)) return members;
  const Forest forest = read_forest(path);
  const fs::path base = path.parent_path();
  for (const ForestInstance& inst : forest.instances)
    members.push_back({"tree of " + path.string() + ":",
                       (inst.tree.is_absolute() ? inst.tree : base / inst.tree).lexically_normal()});
  return members;
}

fs::path obj_materials(const fs::path& obj) {
  fs::path mtl = obj;
  mtl.replace_extension(".mtl");
  return mtl;
}

namespace {
bool is_obj(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".obj";
}
}  // namespace

std::vector<NamedPath> mesh_outputs(const std::string& role, const fs::path& output) {
  std::vector<NamedPath> out{{role, output}};
  if (is_obj(output)) out.push_back({"materials file of " + role, obj_materials(output)});
  return out;
}

void refuse_foreign_materials(std::string_view command, const fs::path& obj) {
  if (!is_obj(obj)) return;
  const fs::path mtl = obj_materials(obj);
  const int fd = ::open(mtl.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return;  // nothing there to lose
  static constexpr char header[] = "# treekit materials\n";
  char head[sizeof header - 1] = {};
  const ssize_t n = ::read(fd, head, sizeof head);
  ::close(fd);
  if (n == static_cast<ssize_t>(sizeof head) && std::memcmp(head, header, sizeof head) == 0) return;
  throw InvalidParameter(std::string(command) + ": -o " + obj.string() + " would replace " + mtl.string() +
                         ", which treekit did not write (an OBJ's materials go to NAME.mtl beside it; move it "
                         "away or choose another name)");
}

}  // namespace treekit::cli
