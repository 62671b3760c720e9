// Fuzzes the PLY reader: any bytes read as a mesh (with the vertex holders `branch` and
// `hero_branch` when present) or throw treekit::Error.
#include <cstddef>
#include <cstdint>

#include "mesh_invariants.h"
#include "temp_input.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static TempInput file(".ply");
  const auto& path = file.write(data, size);
  // read_mesh_parts reads the holders; read_ply skips them like any other element.
  try {
    check_parts_invariants(treekit::read_mesh_parts(path));
  } catch (const treekit::Error&) {
  }
  try {
    check_mesh_invariants(treekit::read_ply(path));
  } catch (const treekit::Error&) {
  }
  return 0;
}
