// Fuzzes the .skin reader: any bytes decode or throw treekit::Error.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <vector>

#include "mesh_invariants.h"
#include "temp_input.h"
#include "treekit/skin/skin_io.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static TempInput file(".skin");
  std::vector<std::uint8_t> bytes(data, data + size);
  // Repair the checksum for half of the inputs so the payload parsing is reached.
  constexpr std::size_t header = 56, crc_at = 48;
  if (size >= header && (data[size - 1] & 1u)) {
    const std::uint32_t crc = treekit::crc32(std::as_bytes(std::span(bytes).subspan(header)));
    std::memcpy(bytes.data() + crc_at, &crc, 4);
  }
  std::optional<treekit::SkinBinding> skin;
  try {
    skin = treekit::read_skin(file.write(bytes.data(), bytes.size()));
  } catch (const treekit::Error&) {
    return 0;
  }
  check_mesh_invariants(skin->mesh);
  if (skin->influence_offsets.size() != skin->mesh.positions.size() + 1) __builtin_trap();
  if (skin->influence_offsets.back() != skin->influences.size()) __builtin_trap();
  for (const auto& in : skin->influences)
    if (in.branch >= skin->branch_count) __builtin_trap();
  // A binding that reads must encode (no treekit::Error here either), and read back to the
  // same bytes.
  const std::vector<std::byte> encoded = treekit::encode_skin(*skin);
  if (treekit::encode_skin(treekit::decode_skin(encoded)) != encoded) __builtin_trap();
  return 0;
}
