#include "treekit/render/image.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wnull-dereference"
#pragma GCC diagnostic ignored "-Wshadow"
#endif
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace treekit {

Image make_image(int width, int height, int channels) {
  if (width <= 0 || height <= 0 || width > 32768 || height > 32768)
    throw InvalidParameter("image size " + std::to_string(width) + "x" + std::to_string(height) +
                           " is outside 1x1 .. 32768x32768");
  if (channels != 3 && channels != 4)
    throw InvalidParameter("image channels " + std::to_string(channels) + " must be 3 or 4");
  Image image;
  image.width = width;
  image.height = height;
  image.channels = channels;
  image.pixels.assign(std::size_t(width) * std::size_t(height) * std::size_t(channels), 0);
  return image;
}

std::vector<std::byte> encode_png(const Image& image) {
  stbi_write_png_compression_level = 9;
  std::vector<std::byte> bytes;
  const auto sink = [](void* context, void* data, int size) {
    auto* out = static_cast<std::vector<std::byte>*>(context);
    const auto* begin = static_cast<const std::byte*>(data);
    out->insert(out->end(), begin, begin + size);
  };
  const int ok = stbi_write_png_to_func(sink, &bytes, image.width, image.height, image.channels, image.pixels.data(),
                                        image.width * image.channels);
  if (!ok)
    throw Error("PNG encoding failed for a " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                " image");
  return bytes;
}

void write_png(const Image& image, const std::filesystem::path& path) {
  write_file_atomically(path, encode_png(image));
}

Image contact_sheet(std::span<const Image> frames, const ContactSheetOptions& options) {
  if (frames.empty()) throw InvalidParameter("contact sheet: no frames");
  const int w = frames[0].width, h = frames[0].height, channels = frames[0].channels;
  for (const Image& f : frames)
    if (f.width != w || f.height != h || f.channels != channels)
      throw InvalidParameter("contact sheet: frames differ in size");
  const int n = static_cast<int>(frames.size());
  int columns = options.columns;
  if (columns <= 0) {
    // The column count whose sheet aspect is closest to 4:3.
    double best = 1e30;
    for (int c = 1; c <= n; ++c) {
      const int rows = (n + c - 1) / c;
      const double aspect = double(c * w) / double(rows * h);
      const double score = std::abs(std::log(aspect / (4.0 / 3.0)));
      if (score < best - 1e-9) {
        best = score;
        columns = c;
      }
    }
  }
  columns = std::min(columns, n);
  const int rows = (n + columns - 1) / columns;
  const int gap = std::max(0, options.gap);
  Image sheet = make_image(columns * w + (columns + 1) * gap, rows * h + (rows + 1) * gap, channels);
  std::uint8_t fill[4];
  for (int c = 0; c < 3; ++c)
    fill[c] = static_cast<std::uint8_t>(std::lround(std::clamp(options.background[c], 0.0f, 1.0f) * 255.0f));
  fill[3] = 255;
  for (std::size_t i = 0; i < sheet.pixels.size(); ++i) sheet.pixels[i] = fill[i % std::size_t(channels)];
  for (int i = 0; i < n; ++i) {
    const int x0 = gap + (i % columns) * (w + gap);
    const int y0 = gap + (i / columns) * (h + gap);
    for (int y = 0; y < h; ++y)
      std::memcpy(sheet.at(x0, y0 + y), frames[static_cast<std::size_t>(i)].at(0, y),
                  std::size_t(w) * std::size_t(channels));
  }
  return sheet;
}

}  // namespace treekit
