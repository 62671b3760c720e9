#include "treekit/render/image.h"

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "treekit/tree/errors.h"

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wnull-dereference"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace treekit {
namespace {

Image gradient(int w, int h, int channels) {
  Image im = make_image(w, h, channels);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < channels; ++c) im.at(x, y)[c] = static_cast<std::uint8_t>((x * 7 + y * 13 + c * 50) & 255);
  return im;
}

Image decode(const std::vector<std::byte>& png) {
  int w = 0, h = 0, n = 0;
  unsigned char* data = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(png.data()),
                                              static_cast<int>(png.size()), &w, &h, &n, 0);
  Image im;
  if (!data) return im;
  im.width = w;
  im.height = h;
  im.channels = n;
  im.pixels.assign(data, data + std::size_t(w) * std::size_t(h) * std::size_t(n));
  stbi_image_free(data);
  return im;
}

std::filesystem::path temp_folder() {
  auto p = std::filesystem::temp_directory_path() / ("treekit_image_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(p);
  return p;
}

TEST(Image, PngRoundTripsExactly) {
  for (int channels : {3, 4}) {
    const Image im = gradient(37, 21, channels);
    const std::vector<std::byte> png = encode_png(im);
    ASSERT_GT(png.size(), 8u);
    EXPECT_EQ(static_cast<unsigned char>(png[1]), 'P');
    EXPECT_EQ(decode(png), im);
    EXPECT_EQ(encode_png(im), png);
  }
}

TEST(Image, WritesAtomicallyAndNamesTheFileOnFailure) {
  const auto dir = temp_folder();
  const Image im = gradient(8, 8, 3);
  write_png(im, dir / "a.png");
  EXPECT_TRUE(std::filesystem::exists(dir / "a.png"));
  const auto bad = dir / "no_such_folder" / "b.png";
  try {
    write_png(im, bad);
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("b.png"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(bad));
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) files += entry.is_regular_file();
  EXPECT_EQ(files, 1u);  // no temporary left behind
  std::filesystem::remove_all(dir);
}

TEST(Image, ContactSheetPlacesFramesInReadingOrder) {
  std::vector<Image> frames;
  for (int i = 0; i < 5; ++i) {
    Image f = make_image(10, 6, 3);
    std::fill(f.pixels.begin(), f.pixels.end(), static_cast<std::uint8_t>(40 * (i + 1)));
    frames.push_back(f);
  }
  ContactSheetOptions options;
  options.columns = 3;
  options.gap = 2;
  const Image sheet = contact_sheet(frames, options);
  EXPECT_EQ(sheet.width, 3 * 10 + 4 * 2);
  EXPECT_EQ(sheet.height, 2 * 6 + 3 * 2);
  for (int i = 0; i < 5; ++i) {
    const int x = 2 + (i % 3) * 12 + 5, y = 2 + (i / 3) * 8 + 3;
    EXPECT_EQ(sheet.at(x, y)[0], 40 * (i + 1)) << "frame " << i;
  }
  EXPECT_EQ(sheet.at(0, 0)[0], 31);                       // the gap colour
  EXPECT_EQ(sheet.at(2 + 2 * 12 + 5, 2 + 8 + 3)[0], 31);  // the empty sixth cell
}

TEST(Image, ContactSheetChoosesAWideLayoutByDefault) {
  std::vector<Image> frames(8, make_image(30, 40, 3));
  const Image sheet = contact_sheet(frames);
  EXPECT_GT(sheet.width, sheet.height);
  EXPECT_THROW(contact_sheet(std::vector<Image>{}), InvalidParameter);
  frames.push_back(make_image(31, 40, 3));
  EXPECT_THROW(contact_sheet(frames), InvalidParameter);
}

TEST(Image, RefusesSillySizes) {
  EXPECT_THROW(make_image(0, 10), InvalidParameter);
  EXPECT_THROW(make_image(10, -1), InvalidParameter);
  EXPECT_THROW(make_image(10, 10, 2), InvalidParameter);
}

}  // namespace
}  // namespace treekit
