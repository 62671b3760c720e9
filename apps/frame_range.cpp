#include "frame_range.h"

#include <charconv>

#include "treekit/tree/errors.h"

namespace treekit::cli {

FrameRange parse_frames(const std::string& text, std::string_view command) {
  auto parse = [&](std::string_view s, std::int32_t& out) {
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    return ec == std::errc{} && end == s.data() + s.size() && !s.empty() && out >= 0;
  };
  FrameRange r;
  const std::size_t dash = text.find('-');
  const bool ok = dash == std::string::npos ? parse(text, r.first) && (r.last = r.first, true)
                                            : parse(std::string_view(text).substr(0, dash), r.first) &&
                                                  parse(std::string_view(text).substr(dash + 1), r.last);
  const std::string where = std::string(command) + ": --frames: ";
  if (!ok)
    throw InvalidParameter(where + "expected A-B with whole frame numbers A <= B (got \"" + printable(text, 40) +
                           "\")");
  if (r.last < r.first)
    throw InvalidParameter(where + "last frame " + std::to_string(r.last) + " is before the first " +
                           std::to_string(r.first));
  // Frames are counted one past the last, in int32, and each frame is real work.
  if (r.last == INT32_MAX) throw InvalidParameter(where + "frame numbers must be below " + std::to_string(INT32_MAX));
  const std::int64_t count = std::int64_t(r.last) - r.first + 1;
  if (count > kMaxFrameCount)
    throw InvalidParameter(where + std::to_string(count) + " frames is more than the " +
                           std::to_string(kMaxFrameCount) + " a command accepts (about 11.5 hours at 24 fps)");
  return r;
}

}  // namespace treekit::cli
