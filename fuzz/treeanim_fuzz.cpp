// Fuzzes the .treeanim reader: any bytes decode or throw treekit::Error.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "treekit/tree/animation.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::byte> bytes(size);
  if (size) std::memcpy(bytes.data(), data, size);
  // Repair the checksum for half of the inputs so the payload parsing is reached.
  constexpr std::size_t header = 56, crc_at = 48;
  if (size >= header && (data[size - 1] & 1u)) {
    const std::uint32_t crc = treekit::crc32(std::span(bytes).subspan(header));
    std::memcpy(bytes.data() + crc_at, &crc, 4);
  }
  try {
    const treekit::TreeAnimation anim = treekit::decode_animation(bytes, "fuzz.treeanim");
    (void)anim;
  } catch (const treekit::Error&) {
  }
  return 0;
}
