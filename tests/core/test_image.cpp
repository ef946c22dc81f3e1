#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/plot.h"

namespace aptk {
namespace {

Image gradient(int w, int h, int c) {
  Image img(w, h, c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) img.at(x, y, k) = float(x + 2 * y + k) / float(w + 2 * h + c);
  return img;
}

TEST(Png, RoundTrip8And16Bit) {
  test::TempDir dir;
  const Image img = gradient(17, 9, 3);
  for (int depth : {8, 16}) {
    const std::string path = dir.file("g" + std::to_string(depth) + ".png");
    PngOptions o;
    o.bit_depth = depth;
    write_png(path, img, o);
    int read_depth = 0;
    const Image back = read_png(path, &read_depth);
    EXPECT_EQ(read_depth, depth);
    ASSERT_EQ(back.width, 17);
    ASSERT_EQ(back.height, 9);
    ASSERT_EQ(back.channels, 3);
    const double q = depth == 8 ? 0.5 / 255 : 0.5 / 65535;
    for (std::size_t i = 0; i < img.pixels.size(); ++i) ASSERT_NEAR(back.pixels[i], img.pixels[i], q + 1e-7);
  }
}

TEST(Png, GrayAndErrors) {
  test::TempDir dir;
  const Image g = gradient(5, 4, 1);
  write_png(dir.file("g.png"), g);
  EXPECT_EQ(read_png(dir.file("g.png")).channels, 1);
  EXPECT_THROW(read_png(dir.file("missing.png")), InputError);
  PngOptions bad;
  bad.bit_depth = 12;
  EXPECT_THROW(write_png(dir.file("x.png"), g, bad), InputError);
  EXPECT_THROW(write_png(dir.file("no/dir/x.png"), g), InputError);
}

TEST(Pfm, RoundTripIsExact) {
  test::TempDir dir;
  Image img = gradient(6, 5, 3);
  img.at(2, 3, 1) = 1234.5f;  // HDR value
  write_pfm(dir.file("a.pfm"), img);
  const Image back = read_pfm(dir.file("a.pfm"));
  EXPECT_EQ(back.pixels, img.pixels);
}

TEST(Exr, RoundTripHalfPrecision) {
  if (!have_openexr()) GTEST_SKIP() << "built without OpenEXR";
  test::TempDir dir;
  Image img = gradient(8, 4, 3);
  img.at(1, 1, 0) = 300.0f;
  write_exr(dir.file("a.exr"), img);
  const Image back = read_exr(dir.file("a.exr"));
  for (std::size_t i = 0; i < img.pixels.size(); ++i)
    ASSERT_NEAR(back.pixels[i], img.pixels[i], 1e-3 * std::max(1.0f, std::fabs(img.pixels[i])));
}

// An OpenEXR header is walked by aptk before OpenEXR allocates what it claims.
TEST(Exr, AHostileHeaderIsRefusedBeforeAnythingIsAllocated) {
  if (!have_openexr()) GTEST_SKIP() << "built without OpenEXR";
  test::TempDir dir;
  auto error_of = [](const auto& f) -> std::string {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "no InputError";
  };
  auto exr = [&](const std::string& name, const std::string& attributes) {
    std::string bytes("\x76\x2f\x31\x01\x02\x00\x00\x00", 8);  // magic, version 2 (scanline)
    bytes += attributes;
    bytes += '\0';
    std::ofstream(dir.file(name), std::ios::binary) << bytes;
    return dir.file(name);
  };
  auto attribute = [](const std::string& name, const std::string& type, const std::string& value, std::int32_t size) {
    std::string a = name + '\0' + type + '\0';
    a.append(reinterpret_cast<const char*>(&size), 4);
    return a + value;
  };
  const std::int32_t box[4] = {0, 0, 99999, 99999};
  const std::string window(reinterpret_cast<const char*>(box), 16);
  const std::string none("\0", 1);
  std::string msg = error_of([&] {
    read_exr(exr("huge.exr", attribute("compression", "compression", none, 1) + attribute("dataWindow", "box2i", window, 16)));
  });
  EXPECT_NE(msg.find("claims 100000 x 100000 pixels, more than its"), std::string::npos) << msg;
  msg = error_of([&] { read_exr(exr("long.exr", attribute("comments", "string", "x", 1 << 30))); });
  EXPECT_NE(msg.find("attribute 'comments' claims 1073741824 bytes where the file has"), std::string::npos) << msg;
  msg = error_of([&] { read_exr(exr("nowindow.exr", attribute("compression", "compression", none, 1))); });
  EXPECT_NE(msg.find("has no dataWindow"), std::string::npos) << msg;
}

TEST(Colormap, SignedIsGreenPositiveRedNegative) {
  Eigen::MatrixXd v(1, 3);
  v << 2.0, 0.0, -1.0;
  const Image img = colorize_signed(v);
  EXPECT_FLOAT_EQ(img.at(0, 0, 1), 1.0f);
  EXPECT_FLOAT_EQ(img.at(0, 0, 0), 0.0f);
  EXPECT_FLOAT_EQ(img.at(1, 0, 0) + img.at(1, 0, 1) + img.at(1, 0, 2), 0.0f);
  EXPECT_FLOAT_EQ(img.at(2, 0, 0), 0.5f);
  EXPECT_FLOAT_EQ(img.at(2, 0, 1), 0.0f);
  const Image gray = colorize_gray(v.cwiseAbs());
  EXPECT_FLOAT_EQ(gray.at(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(gray.at(2, 0), 0.5f);
}

TEST(Plot, DrawsSeriesAndText) {
  PlotSeries s;
  s.label = "error";
  for (int i = 1; i <= 50; ++i) {
    s.x.push_back(i);
    s.y.push_back(std::pow(0.8, i));
  }
  PlotOptions o;
  o.log_y = true;
  o.title = "convergence";
  const Image img = plot({s}, o);
  ASSERT_EQ(img.width, o.width);
  // Some pixels are the first palette colour (blue-ish): the curve was drawn.
  int coloured = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.at(x, y, 2) > 0.5f && img.at(x, y, 0) < 0.3f) ++coloured;
  EXPECT_GT(coloured, 100);
  EXPECT_EQ(text_width("abc"), 21);
}

}  // namespace
}  // namespace aptk
