#pragma once
// "--frames A-B" as the animation commands take it.

#include <cstdint>
#include <string>
#include <string_view>

namespace treekit::cli {

// Most frames one command bakes or deforms.
inline constexpr std::int64_t kMaxFrameCount = 1000000;

struct FrameRange {
  std::int32_t first = 0, last = 0;
};

// "A-B" (inclusive) or "A", whole non-negative frame numbers with A <= B; throws
// InvalidParameter naming `command` and the option otherwise.
FrameRange parse_frames(const std::string& text, std::string_view command);

}  // namespace treekit::cli
