#pragma once
// Typed exceptions for bad input and broken preconditions. Messages are one line and
// name the source (file), the field and the problem.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>

namespace treekit {

// Base of every error treekit throws for bad input.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A tree that violates the model's invariants (see validate.h).
class InvalidTree : public Error {
 public:
  using Error::Error;
};

// A file that cannot be read: truncated, foreign, corrupt, or with a bad field.
class FileError : public Error {
 public:
  using Error::Error;
};

// Parameters out of their documented range.
class InvalidParameter : public Error {
 public:
  using Error::Error;
};

// Long work stopped on request (Ctrl-C).
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

// Untrusted text (file names, names read from files, echoed file content) made safe for a
// terminal: control characters (C0, DEL, C1) and bytes that are not UTF-8 are shown as \xNN
// escapes, and text longer than `max_bytes` is cut with "...". Escaping is idempotent, so
// text may pass through here more than once.
inline std::string printable(std::string_view text, std::size_t max_bytes = 240) {
  std::string out;
  out.reserve(std::min(text.size(), max_bytes) + 8);
  const auto escape = [&out](unsigned char c) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "\\x%02x", c);
    out += buf;
  };
  std::size_t i = 0;
  while (i < text.size()) {
    if (out.size() >= max_bytes) {
      out += "...";
      break;
    }
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) {
      escape(c);
      ++i;
      continue;
    }
    if (c < 0x80) {
      out += char(c);
      ++i;
      continue;
    }
    const std::size_t len = c >= 0xf0 && c <= 0xf4 ? 4 : c >= 0xe0 ? (c <= 0xef ? 3 : 0) : c >= 0xc2 ? 2 : 0;
    bool ok = len > 0 && i + len <= text.size();
    std::uint32_t cp = len == 2 ? c & 0x1fu : len == 3 ? c & 0x0fu : c & 0x07u;
    for (std::size_t k = 1; ok && k < len; ++k) {
      const auto cc = static_cast<unsigned char>(text[i + k]);
      ok = (cc & 0xc0) == 0x80;
      cp = (cp << 6) | (cc & 0x3fu);
    }
    ok = ok && cp >= 0xa0 && !(cp >= 0xd800 && cp <= 0xdfff) && cp <= 0x10ffff && !(len == 3 && cp < 0x800) &&
         !(len == 4 && cp < 0x10000);
    if (!ok) {
      escape(c);
      ++i;
      continue;
    }
    out.append(text.substr(i, len));
    i += len;
  }
  return out;
}

}  // namespace treekit
