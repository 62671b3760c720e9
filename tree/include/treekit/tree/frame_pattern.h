#pragma once
// File names of frame sequences: one printf-style frame field, "%d" or "%0Nd" (zero-padded
// to N digits), in a name such as "sway_%04d.ply"; "%%" is a percent sign.

#include <cstdint>
#include <string>
#include <string_view>

namespace treekit {

struct FramePattern {
  std::string before, after;  // the name around the field (the whole name when there is none)
  int width = 0;              // digits at least, zero-padded
  bool has_field = false;

  // The name of frame `frame` (the name itself when there is no field).
  std::string name(std::int64_t frame) const;
  // True when `file_name` is the name of some frame: the digits, at least `width` of them.
  bool matches(std::string_view file_name) const;
};

// Throws InvalidParameter ("<text>: a name takes one frame field, %d or %04d") for a second
// field or a conversion other than %d; widths run to 10 digits.
FramePattern parse_frame_pattern(std::string_view text);

// The pattern of `file_name`; a name without a field gets "_%04d" before its extension.
FramePattern numbered_frame_pattern(std::string_view file_name);

}  // namespace treekit
