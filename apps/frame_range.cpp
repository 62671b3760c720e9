#include "frame_range.h"

#include <charconv>

#include "treekit/errors.h"

namespace treekit::cli {

FrameRange parse_frames(const std::string& text, std::string_view command) {
  auto parse = [&](std::string_view s, std::int32_t& out) {
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    return ec == std::errc{} && end == s.data() + s.size() && !s.empty() && out >= 0;
  };
  FrameRange r;
  const std::size_t dash = text.find('-');
  const bool ok = dash == std::string::npos
                      ? parse(text, r.first) && (r.last = r.first, true)
                      : parse(std::string_view(text).substr(0, dash), r.first) &&
                            parse(std::string_view(text).substr(dash + 1), r.last);
  const std::string where = std::string(command) + ": --frames: ";
  if (!ok) throw InvalidParameter(where + "expected A-B with whole frame numbers A <= B (got \"" + text + "\")");
  if (r.last < r.first)
    throw InvalidParameter(where + "last frame " + std::to_string(r.last) + " is before the first " +
                           std::to_string(r.first));
  return r;
}

}  // namespace treekit::cli
