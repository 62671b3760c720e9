// Fuzzes the Arbaro XML reader: any text parses and checks, or throws treekit::Error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/species_params.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const treekit::WeberPennParams params = treekit::species_params_from_arbaro_xml(text, "fuzz.xml");
    treekit::check_species_params(params, "fuzz.xml");
  } catch (const treekit::Error&) {
  }
  return 0;
}
