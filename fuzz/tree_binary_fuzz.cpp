// Fuzzes the .tree reader: any bytes either decode or throw treekit::Error.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/validate.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::byte> bytes(size);
  if (size) std::memcpy(bytes.data(), data, size);
  // Most mutations break the checksum; half of the inputs get it repaired so the section
  // parsing behind it is reached too.
  if (size >= 32 && (data[size - 1] & 1u)) {
    const std::uint32_t crc = treekit::crc32(std::span(bytes).subspan(32));
    std::memcpy(bytes.data() + 24, &crc, 4);
  }
  try {
    const treekit::Tree tree = treekit::decode_tree(bytes, "fuzz.tree");
    treekit::validate(tree, "fuzz.tree");
    // A tree that reads and validates must survive a round trip unchanged.
    if (treekit::decode_tree(treekit::encode_tree(tree)) != tree) __builtin_trap();
  } catch (const treekit::Error&) {
  }
  return 0;
}
