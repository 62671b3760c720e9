#pragma once
// 8-bit images, PNG encoding and contact sheets.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

namespace treekit {

// Row-major, top row first, `channels` interleaved bytes a pixel (3: RGB, 4: RGBA).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 3;
  std::vector<std::uint8_t> pixels;

  std::uint8_t* at(int x, int y) {
    return pixels.data() + (std::size_t(y) * std::size_t(width) + std::size_t(x)) * std::size_t(channels);
  }
  const std::uint8_t* at(int x, int y) const {
    return pixels.data() + (std::size_t(y) * std::size_t(width) + std::size_t(x)) * std::size_t(channels);
  }
  friend bool operator==(const Image&, const Image&) = default;
};

Image make_image(int width, int height, int channels = 3);

// PNG bytes (deterministic: the same image always gives the same bytes).
std::vector<std::byte> encode_png(const Image& image);

// Encodes and writes atomically; throws FileError naming the path.
void write_png(const Image& image, const std::filesystem::path& path);

struct ContactSheetOptions {
  int columns = 0;                            // 0: as close to a 4:3 sheet as the frame size allows
  int gap = 4;                                // pixels between frames and at the border
  glm::vec3 background{0.12f, 0.12f, 0.12f};  // sRGB, 0..1
};

// Frames (all the same size and channel count) laid out left to right, top to bottom.
// Precondition: at least one frame.
Image contact_sheet(std::span<const Image> frames, const ContactSheetOptions& options = {});

}  // namespace treekit
