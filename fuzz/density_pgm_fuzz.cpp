// Fuzzes the density map reader (PGM, P2 and P5): any bytes parse into a map whose values
// lie in [0, 1], or throw treekit::Error.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/forest_scatter.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    const treekit::DensityMap map = treekit::density_map_from_pgm(bytes, "fuzz.pgm");
    if (map.values.size() != std::size_t{map.width} * map.height) std::abort();
    for (float v : map.values)
      if (!(v >= 0.0f && v <= 1.0f)) std::abort();
  } catch (const treekit::Error&) {
  }
  return 0;
}
