#include "treekit/tree/frame_pattern.h"

#include <filesystem>

#include "treekit/tree/errors.h"

namespace treekit {

std::string FramePattern::name(std::int64_t frame) const {
  if (!has_field) return before;
  std::string digits = std::to_string(frame);
  const bool negative = !digits.empty() && digits.front() == '-';
  const std::size_t shown = digits.size() - (negative ? 1 : 0);
  if (shown < static_cast<std::size_t>(width)) digits.insert(negative ? 1 : 0, std::size_t(width) - shown, '0');
  return before + digits + after;
}

bool FramePattern::matches(std::string_view file_name) const {
  if (!has_field) return file_name == before;
  if (file_name.size() < before.size() + after.size() || file_name.substr(0, before.size()) != before ||
      file_name.substr(file_name.size() - after.size()) != after)
    return false;
  const std::string_view digits = file_name.substr(before.size(), file_name.size() - before.size() - after.size());
  return !digits.empty() && digits.size() >= static_cast<std::size_t>(width) &&
         digits.find_first_not_of("0123456789") == std::string_view::npos;
}

FramePattern parse_frame_pattern(std::string_view text) {
  constexpr int kMaxWidth = 10;
  FramePattern p;
  std::string* out = &p.before;
  const auto refuse = [&] { throw InvalidParameter(std::string(text) + ": a name takes one frame field, %d or %04d"); };
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '%') {
      *out += text[i];
      continue;
    }
    if (i + 1 < text.size() && text[i + 1] == '%') {
      *out += '%';
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    int width = 0;
    if (j < text.size() && text[j] == '0') ++j;
    for (int digits = 0; j < text.size() && text[j] >= '0' && text[j] <= '9' && digits < 2; ++digits)
      width = width * 10 + (text[j++] - '0');
    if (j >= text.size() || text[j] != 'd' || p.has_field || width > kMaxWidth) refuse();
    p.has_field = true;
    p.width = width;
    out = &p.after;
    i = j;
  }
  return p;
}

FramePattern numbered_frame_pattern(std::string_view file_name) {
  FramePattern p = parse_frame_pattern(file_name);
  if (p.has_field) return p;
  const std::filesystem::path name(p.before);
  p.before = name.stem().string() + "_";
  p.after = name.extension().string();
  p.width = 4;
  p.has_field = true;
  return p;
}

}  // namespace treekit
