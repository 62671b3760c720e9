#pragma once
// The one set of field readers behind treekit's JSON files (trees, forces, forests): every
// error is one line, "<source>: <field>: <problem>", thrown as FileError. Templates over the
// JSON type, since tree files parse numbers straight to float.

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>

#include "treekit/tree/errors.h"

namespace treekit::detail {

[[noreturn]] inline void json_fail(std::string_view source, const std::string& field, const std::string& problem) {
  throw FileError(std::string(source) + ": " + field + ": " + problem);
}

// `field.key`, or `key` at the top level.
inline std::string json_join(const std::string& field, const std::string& key) {
  return field.empty() ? key : field + "." + key;
}

// A finite number.
template <class Json>
double json_number(const Json& v, std::string_view source, const std::string& field) {
  if (!v.is_number()) json_fail(source, field, "expected a number");
  const double d = v.template get<double>();
  if (!std::isfinite(d)) json_fail(source, field, "not a finite number");
  return d;
}

// A whole number in [lo, hi].
template <class Int, class Json>
Int json_integer(const Json& j, std::string_view source, const std::string& field, std::int64_t lo, std::int64_t hi) {
  if (!j.is_number_integer()) json_fail(source, field, "expected an integer");
  const std::int64_t v =
      j.is_number_unsigned()
          ? static_cast<std::int64_t>(std::min<std::uint64_t>(j.template get<std::uint64_t>(), INT64_MAX))
          : j.template get<std::int64_t>();
  if (v < lo || v > hi)
    json_fail(source, field,
              std::to_string(v) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<Int>(v);
}

// An object whose keys are all among `allowed` (a misspelt key is refused, not ignored).
template <class Json>
void json_check_keys(const Json& obj, std::string_view source, const std::string& field,
                     std::initializer_list<const char*> allowed) {
  if (!obj.is_object()) json_fail(source, field.empty() ? "(top level)" : field, "expected an object");
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* a : allowed) known = known || it.key() == a;
    if (!known) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      json_fail(source, json_join(field, it.key()), "unknown field (expected one of: " + list + ")");
    }
  }
}

}  // namespace treekit::detail
