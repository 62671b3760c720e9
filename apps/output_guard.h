#pragma once
// Every subcommand names its inputs and outputs here before any work, so that an output
// never replaces one of the command's own inputs.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace treekit::cli {

// A file on the command line, with the option that named it ("-o", "--vdb", "input").
struct NamedPath {
  std::string role;
  std::filesystem::path path;
};

// Throws InvalidParameter, in one line naming both, when an output is the same file as an
// input (the same inode when both exist, or the same path once folders and symlinks are
// resolved) or two outputs are the same file. Empty paths are skipped. A few stat calls
// per path; nothing is read.
void refuse_output_over_input(std::string_view command, const std::vector<NamedPath>& inputs,
                              const std::vector<NamedPath>& outputs);

// The trees a .forest.json names, as inputs (nothing for another path). Reads the forest file.
std::vector<NamedPath> forest_members(const std::filesystem::path& path);

// The materials file written beside an OBJ (x.obj: x.mtl), as treekit's OBJ writer names it.
std::filesystem::path obj_materials(const std::filesystem::path& obj);

// `output` and, for an .obj (any case), the materials file written beside it, as outputs.
std::vector<NamedPath> mesh_outputs(const std::string& role, const std::filesystem::path& output);

// Throws InvalidParameter when `obj`'s materials file exists and was not written by treekit
// (its first line is not "# treekit materials"): an OBJ output replaces its .mtl.
void refuse_foreign_materials(std::string_view command, const std::filesystem::path& obj);

}  // namespace treekit::cli
