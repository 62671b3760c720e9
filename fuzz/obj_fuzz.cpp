// Fuzzes the OBJ reader: any bytes read as a mesh (bark and leaves apart) or throw
// treekit::Error.
#include <cstddef>
#include <cstdint>

#include "mesh_invariants.h"
#include "temp_input.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static TempInput file(".obj");
  const auto& path = file.write(data, size);
  try {
    check_parts_invariants(treekit::read_mesh_parts(path));
  } catch (const treekit::Error&) {
  }
  // The axes option only changes the conversion, not the parsing: once, forced to Z up.
  try {
    treekit::MeshReadOptions options;
    options.obj_up = treekit::ObjUp::Z;
    check_mesh_invariants(treekit::read_obj(path, options));
  } catch (const treekit::Error&) {
  }
  return 0;
}
