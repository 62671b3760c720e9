// Fuzzes the forest JSON reader: any text parses, or throws treekit::Error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/forest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const treekit::Forest forest = treekit::forest_from_json(text, "fuzz.forest.json");
    (void)forest;
  } catch (const treekit::Error&) {
  }
  return 0;
}
