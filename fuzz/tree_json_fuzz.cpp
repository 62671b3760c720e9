// Fuzzes the .tree.json reader: any text either parses or throws treekit::Error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/validate.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const treekit::Tree tree = treekit::tree_from_json(text, "fuzz.tree.json");
    treekit::validate(tree, "fuzz.tree.json");
    if (treekit::tree_from_json(treekit::tree_to_json(tree)) != tree) __builtin_trap();
  } catch (const treekit::Error&) {
  }
  return 0;
}
