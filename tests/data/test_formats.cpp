// .flo, KITTI flow PNG and image readers: round trips, channel order, and that every kind
// of bad input is refused with a DataError naming the file and the problem.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "data/flo_io.h"
#include "data/image_io.h"
#include "data/io_util.h"
#include "data/kitti_png.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
namespace fs = std::filesystem;

FlowField test_flow(int w, int h) {
  FlowField f(w, h);
  for (int i = 0; i < w * h; ++i) {
    f.u()[i] = std::sin(0.37f * i) * 20.f;
    f.v()[i] = std::cos(0.11f * i) * 7.f - 1.f;
    f.valid[i] = (i % 7) != 3;
  }
  return f;
}

// Runs fn, expects a DataError whose message contains every needle.
template <class Fn>
void expect_error(Fn fn, std::initializer_list<std::string> needles) {
  try {
    fn();
    ADD_FAILURE() << "no DataError thrown";
  } catch (const DataError& e) {
    std::string msg = e.what();
    for (const auto& n : needles)
      EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
  }
}

void write_raw(const fs::path& p, const std::vector<uint8_t>& b) {
  write_bytes(p, b.data(), b.size());
}

TEST(Flo, RoundTripKeepsValuesAndUnknowns) {
  auto dir = occ::testing::temp_dir("flo");
  FlowField f = test_flow(13, 7);
  write_flo(dir / "a.flo", f);
  EXPECT_EQ(fs::file_size(dir / "a.flo"), 12u + 13 * 7 * 8);
  FlowField g = read_flo(dir / "a.flo");
  ASSERT_EQ(g.w, 13);
  ASSERT_EQ(g.h, 7);
  EXPECT_EQ(g.valid, f.valid);
  for (int i = 0; i < 13 * 7; ++i) {
    if (!f.valid[i]) {
      EXPECT_EQ(g.u()[i], 0.f);
      continue;
    }
    EXPECT_EQ(g.u()[i], f.u()[i]);
    EXPECT_EQ(g.v()[i], f.v()[i]);
  }
}

TEST(Flo, HeaderLayoutIsInterleavedLittleEndian) {
  // Hand-built file: 2 x 1, pixel 0 = (1.5, -2), pixel 1 unknown (u = 1e10), NaN counts too.
  std::vector<uint8_t> b(12 + 16);
  float magic = 202021.25f, vals[4] = {1.5f, -2.f, 1e10f, 0.f};
  int32_t w = 2, h = 1;
  std::memcpy(b.data(), &magic, 4);
  std::memcpy(b.data() + 4, &w, 4);
  std::memcpy(b.data() + 8, &h, 4);
  std::memcpy(b.data() + 12, vals, 16);
  FlowField f = decode_flo(b.data(), b.size(), "mem");
  EXPECT_EQ(f.u()[0], 1.5f);
  EXPECT_EQ(f.v()[0], -2.f);
  EXPECT_EQ(f.valid[0], 1);
  EXPECT_EQ(f.valid[1], 0);
  vals[2] = 0.f;  // a NaN component makes the pixel unknown too
  vals[3] = std::nanf("");
  std::memcpy(b.data() + 12, vals, 16);
  EXPECT_EQ(decode_flo(b.data(), b.size(), "mem").valid[1], 0);
}

TEST(Flo, BadFilesGiveClearErrors) {
  auto dir = occ::testing::temp_dir("flobad");
  auto good = encode_flo(test_flow(4, 3));
  auto p = dir / "x.flo";
  auto with = [&](auto edit) {
    auto b = good;
    edit(b);
    write_raw(p, b);
  };
  with([](auto& b) { b[0] ^= 1; });
  expect_error([&] { read_flo(p); }, {p.string(), "magic"});
  with([](auto& b) {
    int32_t v = -4;
    std::memcpy(b.data() + 4, &v, 4);
  });
  expect_error([&] { read_flo(p); }, {p.string(), "positive"});
  with([](auto& b) {
    int32_t v = 100000;
    std::memcpy(b.data() + 8, &v, 4);
  });
  expect_error([&] { read_flo(p); }, {p.string(), "32768"});
  with([](auto& b) { b.resize(b.size() - 5); });
  expect_error([&] { read_flo(p); }, {p.string(), "truncated"});
  with([](auto& b) { b.resize(7); });
  expect_error([&] { read_flo(p); }, {p.string(), "truncated"});
  with([](auto& b) { b.push_back(0); });
  expect_error([&] { read_flo(p); }, {p.string(), "trailing"});
  expect_error([&] { read_flo(dir / "missing.flo"); }, {"missing.flo", "cannot open"});
  expect_error([&] { read_flo(dir); }, {dir.string()});
}

TEST(Flo, ReadsMiddleburyUnknownsLikeARawParse) {
  OCCFLOW_REQUIRE_DATA("middlebury/RubberWhale/flow10.flo");
  auto path = occ::testing::shared_data_dir() / "middlebury/RubberWhale/flow10.flo";
  auto raw = read_bytes(path);
  FlowField f = read_flo(path);
  size_t unknown = 0;
  for (size_t i = 0; i < size_t(f.w) * f.h; ++i) {
    float uv[2];
    std::memcpy(uv, raw.data() + 12 + 8 * i, 8);
    bool unk = std::fabs(uv[0]) > 1e9f || std::fabs(uv[1]) > 1e9f;
    unknown += unk;
    ASSERT_EQ(f.valid[i], unk ? 0 : 1);
    if (!unk) {
      ASSERT_EQ(f.u()[i], uv[0]);
    }
  }
  EXPECT_EQ(f.w, 584);
  EXPECT_GT(unknown, 1000u);  // RubberWhale has a band of unknown flow
}

TEST(KittiPng, ChannelOrderAndScale) {
  auto dir = occ::testing::temp_dir("kitti");
  // Written through OpenCV in B, G, R order: R = u*64 + 2^15, G = v*64 + 2^15, B = valid.
  cv::Mat m(2, 3, CV_16UC3, cv::Scalar(0, 0, 0));
  m.at<cv::Vec3w>(0, 1) = cv::Vec3w(1, 32768 - 128, 32768 + 192);  // u = 3, v = -2
  m.at<cv::Vec3w>(1, 2) = cv::Vec3w(1, 32768 + 32, 32768 - 1);     // u = -1/64, v = 0.5
  ASSERT_TRUE(cv::imwrite((dir / "f.png").string(), m));
  FlowField f = read_kitti_flow(dir / "f.png");
  ASSERT_EQ(f.w, 3);
  ASSERT_EQ(f.h, 2);
  EXPECT_EQ(f.count_valid(), 2u);
  EXPECT_FLOAT_EQ(f.u()[1], 3.f);
  EXPECT_FLOAT_EQ(f.v()[1], -2.f);
  EXPECT_FLOAT_EQ(f.u()[5], -1.f / 64);
  EXPECT_FLOAT_EQ(f.v()[5], 0.5f);
  EXPECT_EQ(f.valid[0], 0);
}

TEST(KittiPng, RoundTrip) {
  auto dir = occ::testing::temp_dir("kittirt");
  FlowField f = test_flow(31, 9);
  write_kitti_flow(dir / "rt.png", f);
  FlowField g = read_kitti_flow(dir / "rt.png");
  EXPECT_EQ(g.valid, f.valid);
  for (int i = 0; i < 31 * 9; ++i) {
    if (!f.valid[i]) continue;
    EXPECT_NEAR(g.u()[i], f.u()[i], 1.0 / 128 + 1e-6);
    EXPECT_NEAR(g.v()[i], f.v()[i], 1.0 / 128 + 1e-6);
  }
}

TEST(KittiPng, NonFiniteOrOutOfRangeVectorsAreWrittenInvalid) {
  // They were once written valid at (-512, -512) px, the clamp of NaN.
  auto dir = occ::testing::temp_dir("kittinan");
  FlowField f(4, 1);
  const float nan = std::nanf(""), inf = INFINITY;
  const float u[4] = {1.5f, nan, inf, 600.f}, v[4] = {-2.f, 0.f, 0.f, 0.f};
  for (int i = 0; i < 4; ++i) {
    f.u()[i] = u[i];
    f.v()[i] = v[i];
  }
  write_kitti_flow(dir / "nan.png", f);
  FlowField g = read_kitti_flow(dir / "nan.png");
  EXPECT_EQ(g.valid, (std::vector<uint8_t>{1, 0, 0, 0}));
  EXPECT_NEAR(g.u()[0], 1.5f, 1e-6);
}

TEST(KittiPng, SparseTestFileAndBadInput) {
  auto dir = occ::testing::temp_dir("kittibad");
  cv::Mat m8(4, 4, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::imwrite((dir / "eight.png").string(), m8);
  expect_error([&] { read_kitti_flow(dir / "eight.png"); }, {"eight.png", "16-bit"});
  auto b = read_bytes(dir / "eight.png");
  b.resize(b.size() / 2);
  write_raw(dir / "trunc.png", b);
  expect_error([&] { read_kitti_flow(dir / "trunc.png"); }, {"trunc.png"});

  OCCFLOW_REQUIRE_DATA("mmflow_testdata/sparse_flow.png");
  FlowField f =
      read_kitti_flow(occ::testing::shared_data_dir() / "mmflow_testdata/sparse_flow.png");
  EXPECT_GT(f.count_valid(), 0u);
  EXPECT_LT(f.count_valid(), size_t(f.w) * f.h);  // sparse
}

TEST(Image, RgbOrderAndRange) {
  auto dir = occ::testing::temp_dir("img");
  cv::Mat m(3, 5, CV_8UC3, cv::Scalar(10, 20, 30));  // B, G, R
  m.at<cv::Vec3b>(2, 4) = cv::Vec3b(255, 0, 128);
  for (const char* ext : {".png", ".ppm", ".bmp"}) {
    auto p = dir / (std::string("a") + ext);
    ASSERT_TRUE(cv::imwrite(p.string(), m));
    Image img = read_image(p);
    ASSERT_EQ(img.w, 5);
    ASSERT_EQ(img.h, 3);
    EXPECT_FLOAT_EQ(img.at(0, 0, 0), 30 / 255.f) << ext;
    EXPECT_FLOAT_EQ(img.at(1, 0, 0), 20 / 255.f) << ext;
    EXPECT_FLOAT_EQ(img.at(2, 0, 0), 10 / 255.f) << ext;
    EXPECT_FLOAT_EQ(img.at(0, 2, 4), 128 / 255.f) << ext;
    EXPECT_FLOAT_EQ(img.at(2, 2, 4), 1.f) << ext;
  }
  // JPEG is lossy: a flat colour comes back within a few levels.
  cv::Mat flat(16, 16, CV_8UC3, cv::Scalar(40, 120, 200));
  cv::imwrite((dir / "f.jpg").string(), flat);
  Image j = read_image(dir / "f.jpg");
  EXPECT_NEAR(j.at(0, 8, 8), 200 / 255.f, 4 / 255.f);
  EXPECT_NEAR(j.at(2, 8, 8), 40 / 255.f, 4 / 255.f);
  // write_image round trip (8-bit quantisation).
  Image img(4, 2);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = float(i % 11) / 10.f;
  write_image(dir / "w.png", img);
  Image back = read_image(dir / "w.png");
  for (size_t i = 0; i < img.data.size(); ++i)
    EXPECT_NEAR(back.data[i], img.data[i], 0.5 / 255 + 1e-6);
}

TEST(Image, BadInputGivesClearErrors) {
  auto dir = occ::testing::temp_dir("imgbad");
  write_raw(dir / "empty.png", {});
  expect_error([&] { read_image(dir / "empty.png"); }, {"empty.png", "empty"});
  write_raw(dir / "text.png", {'h', 'e', 'l', 'l', 'o'});
  expect_error([&] { read_image(dir / "text.png"); }, {"text.png", "not a supported image"});
  std::string big = "P6\n40000 40000\n255\n";
  write_raw(dir / "big.ppm", std::vector<uint8_t>(big.begin(), big.end()));
  expect_error([&] { read_image(dir / "big.ppm"); }, {"big.ppm", "32768"});
  std::string neg = "P6\n-3 4\n255\n";
  write_raw(dir / "neg.ppm", std::vector<uint8_t>(neg.begin(), neg.end()));
  expect_error([&] { read_image(dir / "neg.ppm"); }, {"neg.ppm", "PNM"});
  std::string shortp = "P6\n4 4\n255\nabc";
  write_raw(dir / "short.ppm", std::vector<uint8_t>(shortp.begin(), shortp.end()));
  expect_error([&] { read_image(dir / "short.ppm"); }, {"short.ppm", "decode"});
  cv::Mat m(20, 20, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::imwrite((dir / "ok.png").string(), m);
  auto b = read_bytes(dir / "ok.png");
  b.resize(40);
  write_raw(dir / "cut.png", b);
  expect_error([&] { read_image(dir / "cut.png"); }, {"cut.png"});
  expect_error([&] { read_image(dir / "nope.png"); }, {"nope.png", "cannot open"});
}

TEST(Mask, ReadsNonZeroAsOne) {
  auto dir = occ::testing::temp_dir("mask");
  Mask m(6, 4);
  m.at(1, 2) = 1;
  m.at(3, 5) = 1;
  write_mask(dir / "m.png", m);
  Mask r = read_mask(dir / "m.png");
  EXPECT_EQ(r.data, m.data);
  OCCFLOW_REQUIRE_DATA("mmflow_testdata/0000000-occ_01.png");
  Mask o = read_mask(occ::testing::shared_data_dir() / "mmflow_testdata/0000000-occ_01.png");
  EXPECT_EQ(o.w, 50);
  EXPECT_GT(o.count(), 0u);
  EXPECT_LT(o.count(), 2500u);
}

}  // namespace
