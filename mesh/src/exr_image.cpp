#include "treekit/mesh/exr_image.h"

#include <array>
#include <cstring>
#include <string>
#include <string_view>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

// OpenEXR stores everything little-endian.
class ExrBytes {
 public:
  void u8(std::uint8_t v) { bytes_.push_back(std::byte{v}); }
  void i32(std::int32_t v) { little(static_cast<std::uint32_t>(v), 4); }
  void u64(std::uint64_t v) { little(v, 8); }
  void f32(float v) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &v, 4);
    little(bits, 4);
  }
  void text(std::string_view s) {  // NUL-terminated
    for (char c : s) u8(static_cast<std::uint8_t>(c));
    u8(0);
  }
  // An attribute: name, type name, byte size, then the caller writes its value.
  void attribute(std::string_view name, std::string_view type, std::int32_t size) {
    text(name);
    text(type);
    i32(size);
  }
  void put_u64_at(std::size_t at, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) bytes_[at + std::size_t(i)] = std::byte{static_cast<std::uint8_t>(v >> (8 * i))};
  }
  std::size_t size() const { return bytes_.size(); }
  std::vector<std::byte> take() { return std::move(bytes_); }

 private:
  void little(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes_.push_back(std::byte{static_cast<std::uint8_t>(v >> (8 * i))});
  }
  std::vector<std::byte> bytes_;
};

void box(ExrBytes& out, const HalfImage& image) {
  out.i32(0);
  out.i32(0);
  out.i32(image.width - 1);
  out.i32(image.height - 1);
}

}  // namespace

std::vector<std::byte> encode_exr(const HalfImage& image) {
  if (image.width < 1 || image.height < 1 ||
      image.rgba.size() != 4 * std::size_t(image.width) * std::size_t(image.height))
    throw InvalidParameter("EXR image " + std::to_string(image.width) + "x" + std::to_string(image.height) + " with " +
                           std::to_string(image.rgba.size()) + " half values is not a whole RGBA image");
  ExrBytes out;
  out.i32(20000630);  // magic
  out.i32(2);         // version 2, single-part scanline file
  // Channels in the alphabetical order the format requires; each is HALF (1), not
  // perceptually linear, sampled every pixel.
  constexpr std::array<char, 4> kChannels{'A', 'B', 'G', 'R'};
  out.attribute("channels", "chlist", 4 * 18 + 1);
  for (char c : kChannels) {
    out.text(std::string_view(&c, 1));
    out.i32(1);
    out.u8(0);
    out.u8(0);
    out.u8(0);
    out.u8(0);
    out.i32(1);
    out.i32(1);
  }
  out.u8(0);
  out.attribute("compression", "compression", 1);
  out.u8(0);  // none
  out.attribute("dataWindow", "box2i", 16);
  box(out, image);
  out.attribute("displayWindow", "box2i", 16);
  box(out, image);
  out.attribute("lineOrder", "lineOrder", 1);
  out.u8(0);  // increasing y
  out.attribute("pixelAspectRatio", "float", 4);
  out.f32(1.0f);
  out.attribute("screenWindowCenter", "v2f", 8);
  out.f32(0.0f);
  out.f32(0.0f);
  out.attribute("screenWindowWidth", "float", 4);
  out.f32(1.0f);
  out.u8(0);  // end of header

  // One scanline a block: the offset table, then each line as y, byte count and the
  // channels one after another.
  const std::size_t table = out.size();
  for (int y = 0; y < image.height; ++y) out.u64(0);
  const std::int32_t line_bytes = 4 * 2 * image.width;
  constexpr std::array<int, 4> kRgbaOffset{3, 2, 1, 0};  // A, B, G, R within an RGBA pixel
  for (int y = 0; y < image.height; ++y) {
    out.put_u64_at(table + 8 * std::size_t(y), out.size());
    out.i32(y);
    out.i32(line_bytes);
    const std::uint16_t* row = image.rgba.data() + 4 * std::size_t(y) * std::size_t(image.width);
    for (int c : kRgbaOffset)
      for (int x = 0; x < image.width; ++x) {
        const std::uint16_t h = row[4 * std::size_t(x) + std::size_t(c)];
        out.u8(static_cast<std::uint8_t>(h & 0xFF));
        out.u8(static_cast<std::uint8_t>(h >> 8));
      }
  }
  return out.take();
}

void write_exr(const HalfImage& image, const std::filesystem::path& path) {
  write_file_atomically(path, encode_exr(image));
}

}  // namespace treekit
