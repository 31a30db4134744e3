#include <sd/core/error.h>
#include <sd/core/image/image.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>

#include "fixtures.h"

using namespace sd;

TEST_CASE("8-bit quantization is round(clamp(v,0,1)*255)", "[core][image]") {
  CHECK(quantize_u8(-0.5f) == 0);
  CHECK(quantize_u8(0.0f) == 0);
  CHECK(quantize_u8(1.0f / 255.0f * 0.49f) == 0);
  CHECK(quantize_u8(1.0f / 255.0f * 0.51f) == 1);
  CHECK(quantize_u8(0.5f) == 128);  // 127.5 rounds half away from zero
  CHECK(quantize_u8(1.7f) == 255);
  CHECK(quantize_u8(std::nanf("")) == 0);
}

TEST_CASE("PNG and EXR round trips", "[core][image]") {
  test::TempDir dir;
  Image img(19, 7, 3);
  for (std::size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<float>((i * 37 % 300) / 280.0) - 0.05f;
  write_image(dir / "a.png", img);
  const Image back = read_image(dir / "a.png");
  REQUIRE(back.width == 19);
  REQUIRE(back.height == 7);
  REQUIRE(back.channels == 3);
  for (std::size_t i = 0; i < img.data.size(); ++i)
    CHECK(back.data[i] * 255.0f == Approx(quantize_u8(img.data[i])).margin(1e-3));

  Image smooth(40, 30, 3);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x)
      for (int c = 0; c < 3; ++c) smooth.at(x, y, c) = (x + 2 * y + 20 * c) / 120.0f;
  write_image(dir / "a.jpg", smooth);
  const Image jpg = read_image(dir / "a.jpg");
  REQUIRE(jpg.width == 40);
  REQUIRE(jpg.channels == 3);
  double err = 0;
  for (std::size_t i = 0; i < smooth.data.size(); ++i) err += std::abs(jpg.data[i] - smooth.data[i]);
  CHECK(err / smooth.data.size() < 0.02);  // lossy, but the same picture

  Image five(5, 4, 5);
  for (std::size_t i = 0; i < five.data.size(); ++i) five.data[i] = 0.001f * i - 0.3f;
  write_image(dir / "b.exr", five, {"R", "G", "B", "A", "Z"});
  const Image e = read_image(dir / "b.exr");
  REQUIRE(e.channels == 5);
  CHECK(e.data == five.data);
}

TEST_CASE("image errors name the file and leave no partial output", "[core][image]") {
  test::TempDir dir;
  test::write_text(dir / "bad.png", "this is not a png");
  CHECK_THROWS_AS(read_image(dir / "bad.png"), InvalidInput);
  CHECK_THROWS_AS(read_image(dir / "missing.png"), IoError);
  Image empty;
  CHECK_THROWS_AS(write_image(dir / "empty.png", empty), InvalidInput);
  CHECK_FALSE(std::filesystem::exists(dir / "empty.png"));
  CHECK(std::distance(std::filesystem::directory_iterator(dir.path()), {}) == 1);  // only bad.png, no temporaries
}

TEST_CASE("side_by_side places panels left to right", "[core][image]") {
  Image a(10, 8, 3, 1.0f), b(12, 6, 3, 0.0f);
  const Image s = side_by_side({a, b}, {"before", "after"});
  REQUIRE(s.channels == 3);
  CHECK(s.width == 8 + 10 + 8 + 12 + 8);
  CHECK(s.height > 8);
  // A pixel inside panel a is white, inside panel b black.
  const int label_h = s.height - 8 - 8;
  CHECK(s.at(8 + 5, label_h + 4, 0) == 1.0f);
  CHECK(s.at(8 + 10 + 8 + 5, label_h + 3, 1) == 0.0f);
}
