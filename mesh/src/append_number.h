#pragma once
// Numbers into text in their shortest exact form (std::to_chars): what the OBJ and glTF
// writers print. Internal to the mesh library.

#include <charconv>
#include <string>

namespace treekit::detail {

template <class Number>
void append_number(std::string& out, Number v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

}  // namespace treekit::detail
