#pragma once
// Half-float RGBA images and their OpenEXR files (single part, scanlines, uncompressed):
// what Unreal, Houdini and Blender read as 16-bit float textures, with no library needed to
// write them.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace treekit {

// Half-float RGBA pixels (IEEE 754 binary16 bits), row-major, top row first.
struct HalfImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> rgba;
  friend bool operator==(const HalfImage&, const HalfImage&) = default;
};

// The EXR bytes: channels R, G, B, A (HALF), data and display window 0..width-1 ×
// 0..height-1, increasing-y line order. Precondition: width, height ≥ 1 and
// rgba.size() == 4 × width × height.
std::vector<std::byte> encode_exr(const HalfImage& image);

// Encodes and writes atomically; throws FileError naming the path.
void write_exr(const HalfImage& image, const std::filesystem::path& path);

}  // namespace treekit
