#pragma once
// The --up and --obj-indices options of the commands that write or read OBJ files.

#include <map>
#include <string>

#include <CLI/CLI.hpp>

#include "treekit/mesh/mesh_io.h"

namespace treekit::cli {

// Writers: y (OBJ's convention, the default) or z (treekit's axes).
inline CLI::Option* add_obj_up_write_option(CLI::App& cmd, ObjUp& up) {
  static const std::map<std::string, ObjUp> names{{"y", ObjUp::Y}, {"z", ObjUp::Z}};
  return cmd.add_option("--up", up, "OBJ axes: y (the OBJ convention) or z (treekit's own, Z up)")
      ->transform(CLI::CheckedTransformer(names, CLI::ignore_case))
      ->default_str("y");
}

// Readers: auto (treekit's own Z-up OBJ files as they are, any other OBJ as Y up), y or z.
inline CLI::Option* add_obj_up_read_option(CLI::App& cmd, ObjUp& up) {
  static const std::map<std::string, ObjUp> names{{"auto", ObjUp::Auto}, {"y", ObjUp::Y}, {"z", ObjUp::Z}};
  return cmd
      .add_option("--up", up, "Axes of an OBJ input: auto (treekit's Z-up files as they are, others Y up), y or z")
      ->transform(CLI::CheckedTransformer(names, CLI::ignore_case))
      ->default_str("auto");
}

// Writers: relative indices (the default: shorter) or absolute, for readers that need them.
inline CLI::Option* add_obj_indices_option(CLI::App& cmd, bool& relative) {
  static const std::map<std::string, bool> names{{"relative", true}, {"absolute", false}};
  return cmd
      .add_option("--obj-indices", relative,
                  "OBJ face indices: relative (negative, into each piece's own vertices: shorter) or absolute")
      ->transform(CLI::CheckedTransformer(names, CLI::ignore_case))
      ->default_str("relative");
}

}  // namespace treekit::cli
