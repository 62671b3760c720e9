// Fuzzes the force-field JSON reader: any text parses, or throws treekit::Error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/forces.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const treekit::ForceField field = treekit::forces_from_json(text, "fuzz.forces.json");
    // A field that reads must evaluate to finite values.
    const glm::vec3 v = treekit::wind_velocity(field, glm::vec3(1.0f, 2.0f, 3.0f), 1.5);
    if (!(v.x == v.x && v.y == v.y && v.z == v.z)) __builtin_trap();
  } catch (const treekit::Error&) {
  }
  return 0;
}
