// The layered photo generator: exact flow with photo layers and non-rigid motion (warping
// reconstructs frame 1 where visible, forward and backward flows agree), real occlusions,
// motion magnitudes from sub-pixel to tens of pixels, determinism, the dataset round trip,
// and the exclusion of evaluation images by content hash (SHA-256 checked on known vectors).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>

#include "data/dataset.h"
#include "data/flow_ops.h"
#include "data/image_io.h"
#include "data/sha256.h"
#include "data/synth/layered.h"
#include "data/synth/photo_exclusions.h"
#include "data/synth/photo_library.h"
#include "tests/common/occflow_binary.h"
#include "tests/common/test_data.h"

namespace {
using namespace occ::data;
using namespace occ::data::synth;
namespace synth = occ::data::synth;
namespace fs = std::filesystem;

// A stand-in for real photographs: smooth random colour fields with fine detail, so the
// tests need no fetched files.
synth::Photo fake_photo(int w, int h, uint64_t seed) {
  occ::Rng rng(seed);
  synth::Photo p;
  p.w = w;
  p.h = h;
  p.rgb.resize(size_t(w) * h * 3);
  double f[3][4];
  for (auto& c : f)
    for (double& v : c) v = rng.uniform(0.02, 0.3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const double v = 0.5 + 0.2 * std::sin(f[c][0] * x + f[c][1] * y) +
                         0.2 * std::sin(f[c][2] * x - f[c][3] * y + c);
        p.rgb[(size_t(y) * w + x) * 3 + c] = uint8_t(std::clamp(v, 0.0, 1.0) * 255);
      }
  return p;
}

PhotoLibrary fake_library() {
  PhotoLibrary lib;
  for (int i = 0; i < 4; ++i) {
    lib.photos.push_back(fake_photo(400 + 37 * i, 300 + 23 * i, 100 + i));
    lib.names.push_back("fake" + std::to_string(i));
    lib.sha256.push_back("-");
  }
  return lib;
}

LayeredConfig small_config() {
  LayeredConfig cfg;
  cfg.w = 160;
  cfg.h = 128;
  cfg.foreground.translation = 20;
  cfg.background.translation = 10;
  cfg.noise = 0;
  cfg.brightness = cfg.contrast = 0;
  return cfg;
}

double visible_error(const Image& a, const Image& b, const FlowField& f, const Mask& occ,
                     size_t* n_out) {
  Image w = warp_image(b, f);
  double s = 0;
  size_t n = 0;
  for (int y = 2; y < a.h - 2; ++y)
    for (int x = 2; x < a.w - 2; ++x) {
      const size_t i = size_t(y) * a.w + x;
      if (occ.data[i]) continue;
      for (int c = 0; c < 3; ++c) s += std::fabs(a.plane(c)[i] - w.plane(c)[i]);
      ++n;
    }
  *n_out = n;
  return s / (3.0 * n);
}

TEST(Sha256, KnownVectors) {
  auto h = [](const std::string& s) {
    return sha256_hex(reinterpret_cast<const uint8_t*>(s.data()), s.size());
  };
  EXPECT_EQ(h(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(h("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  // 56 bytes: the length no longer fits the first padding block.
  EXPECT_EQ(h("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(h(std::string(1000, 'a')),
            "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3");
}

TEST(Layered, WarpWithGroundTruthReconstructsVisiblePixels) {
  const PhotoLibrary lib = fake_library();
  const LayeredConfig cfg = small_config();
  for (uint64_t i = 1; i <= 4; ++i) {
    Rendered r = generate_layered(cfg, lib, 7, i);
    size_t n = 0, nb = 0, nz = 0;
    const double e = visible_error(r.img1, r.img2, r.flow, r.occ, &n);
    const double eb = visible_error(r.img2, r.img1, r.flow_b, r.occ_b, &nb);
    const double ez = visible_error(r.img1, r.img2, FlowField(cfg.w, cfg.h), r.occ, &nz);
    std::printf("sample %d: visible error %.4f / %.4f, zero flow %.4f, occluded %zu\n", int(i), e,
                eb, ez, r.occ.count());
    EXPECT_GT(n, size_t(0.3 * cfg.w * cfg.h));
    // Anti-aliased edges blend two layers' colours in a one-pixel band, and bilinear
    // resampling of the photos costs a little: the bulk is exact.
    EXPECT_LT(e, 0.012) << "sample " << i;
    EXPECT_LT(eb, 0.012) << "sample " << i;
    EXPECT_GT(ez, 3 * e) << "sample " << i;
    EXPECT_GT(r.occ.count(), 0u);
    const Mask in = in_frame_mask(r.flow);
    for (size_t k = 0; k < in.data.size(); ++k) {
      ASSERT_EQ(r.oof.data[k], !in.data[k]);
      if (r.oof.data[k]) {
        ASSERT_TRUE(r.occ.data[k]);
      }
    }
  }
}

TEST(Layered, ForwardAndBackwardFlowAgreeThroughTheNonRigidPart) {
  const PhotoLibrary lib = fake_library();
  LayeredConfig cfg = small_config();
  cfg.foreground.nonrigid = cfg.background.nonrigid = 4;
  Rendered r = generate_layered(cfg, lib, 3, 2);
  size_t bad = 0, n = 0;
  for (int y = 0; y < r.flow.h; ++y)
    for (int x = 0; x < r.flow.w; ++x) {
      const size_t i = size_t(y) * r.flow.w + x;
      if (r.occ.data[i]) continue;
      const float qx = x + r.flow.u()[i], qy = y + r.flow.v()[i];
      const float bu = sample_bilinear(r.flow_b.u(), r.flow.w, r.flow.h, qx, qy);
      const float bv = sample_bilinear(r.flow_b.v(), r.flow.w, r.flow.h, qx, qy);
      ++n;
      // Bilinear interpolation of a smooth field: 0.02 px covers its curvature.
      bad += std::hypot(r.flow.u()[i] + bu, r.flow.v()[i] + bv) > 0.02;
    }
  EXPECT_LT(double(bad) / n, 0.05);
}

TEST(Layered, WarpInversionIsExact) {
  Warp w;
  w.waves = {{0.05, 0.02, 0.3, 2.0, -1.0}, {-0.03, 0.04, 1.1, 1.5, 2.5}};
  for (double x : {-10.0, 3.0, 57.5})
    for (double y : {0.0, 41.0, 99.0}) {
      double dx, dy, px, py;
      w.displace(x, y, dx, dy);
      w.invert(x + dx, y + dy, px, py);
      EXPECT_NEAR(px, x, 1e-4);
      EXPECT_NEAR(py, y, 1e-4);
    }
}

TEST(Layered, MotionSpansSubPixelToLarge) {
  const PhotoLibrary lib = fake_library();
  LayeredConfig cfg = small_config();
  cfg.w = 96;
  cfg.h = 80;
  cfg.foreground.translation = 48;
  cfg.background.translation = 24;
  double lo = 1e9, hi = 0;
  for (uint64_t i = 1; i <= 24; ++i) {
    const Rendered r = generate_layered(cfg, lib, 11, i);
    // The median magnitude of a sample: its background's motion.
    std::vector<float> m;
    for (size_t k = 0; k < r.flow.data.size() / 2; ++k)
      m.push_back(std::hypot(r.flow.u()[k], r.flow.v()[k]));
    std::nth_element(m.begin(), m.begin() + m.size() / 2, m.end());
    lo = std::min(lo, double(m[m.size() / 2]));
    hi = std::max(hi, double(*std::max_element(m.begin(), m.end())));
  }
  std::printf("median background motion down to %.2f px, largest motion %.1f px\n", lo, hi);
  EXPECT_LT(lo, 2.0);
  EXPECT_GT(hi, 30.0);
}

TEST(Layered, DeterministicBySeedAndIndex) {
  const PhotoLibrary lib = fake_library();
  const LayeredConfig cfg = small_config();
  const Rendered a = generate_layered(cfg, lib, 5, 3), b = generate_layered(cfg, lib, 5, 3);
  EXPECT_EQ(a.img1.data, b.img1.data);
  EXPECT_EQ(a.img2.data, b.img2.data);
  EXPECT_EQ(a.flow.data, b.flow.data);
  EXPECT_EQ(a.occ.data, b.occ.data);
  EXPECT_NE(a.img1.data, generate_layered(cfg, lib, 5, 4).img1.data);
  EXPECT_NE(a.img1.data, generate_layered(cfg, lib, 6, 3).img1.data);
}

TEST(Layered, PhotometricOptionsChangeFrameTwoOnly) {
  const PhotoLibrary lib = fake_library();
  const LayeredConfig plain = small_config();
  LayeredConfig lit = plain;
  lit.brightness = 0.3;
  lit.contrast = 0.3;
  const Rendered a = generate_layered(plain, lib, 9, 1), b = generate_layered(lit, lib, 9, 1);
  EXPECT_EQ(a.img1.data, b.img1.data);
  EXPECT_NE(a.img2.data, b.img2.data);
  EXPECT_EQ(a.flow.data, b.flow.data);
  LayeredConfig noisy = plain;
  noisy.noise = 0.05;
  noisy.blur = 2;
  EXPECT_NE(a.img1.data, generate_layered(noisy, lib, 9, 1).img1.data);
}

TEST(Layered, FramesAreThinBarsTheBackgroundShowsThrough) {
  Shape s;
  s.kind = Shape::kFrame;
  s.ry = 4;  // the seat: (-20, 0) .. (20, 0)
  s.rx = 1;  // two legs: x = -15 and x = 15, y = 0 .. 30
  s.px = {-20, 20, -15, -15, 15, 15};
  s.py = {0, 0, 0, 30, 0, 30};
  s.finalize();
  EXPECT_TRUE(s.contains(0, 3.5));
  EXPECT_FALSE(s.contains(0, 4.5));
  EXPECT_TRUE(s.contains(-15.9, 20));
  EXPECT_FALSE(s.contains(-13.5, 20));
  EXPECT_FALSE(s.contains(0, 20));  // between the legs
  EXPECT_TRUE(s.contains(15, 30.9));
  EXPECT_FALSE(s.contains(15, 31.5));
  EXPECT_LE(s.bx0, -24);
  EXPECT_GE(s.by1, 31);

  // Every foreground layer a frame: the flow is still exact, and the layers are thin.
  const PhotoLibrary lib = fake_library();
  LayeredConfig cfg = small_config();
  cfg.frame_fraction = 1;
  const Scene sc = random_layered_scene(cfg, lib, 11);
  ASSERT_GT(sc.layers.size(), 1u);
  for (size_t l = 1; l < sc.layers.size(); ++l) {
    const Shape& f = sc.layers[l].shape;
    ASSERT_EQ(f.kind, Shape::kFrame);
    int in = 0, n = 0;
    for (double y = f.by0; y <= f.by1; y += 0.5)
      for (double x = f.bx0; x <= f.bx1; x += 0.5, ++n) in += f.contains(x, y);
    EXPECT_LT(in, n / 2) << "layer " << l << " covers most of its box";
  }
  for (uint64_t i = 1; i <= 3; ++i) {
    Rendered r = generate_layered(cfg, lib, 7, i);
    size_t n = 0;
    EXPECT_LT(visible_error(r.img1, r.img2, r.flow, r.occ, &n), 0.012) << "sample " << i;
  }
  EXPECT_NE(generate_layered(cfg, lib, 7, 1).img1.data,
            generate_layered(small_config(), lib, 7, 1).img1.data);
}

// The photo folder of the tests: two generated images and, when the shared samples are
// here, copies of every evaluation image under other names.
fs::path write_photo_folder(size_t* n_evaluation) {
  const fs::path dir = occ::testing::temp_dir("photos");
  fs::create_directories(dir / "sub");
  for (int i = 0; i < 2; ++i) {
    const synth::Photo p = fake_photo(200, 150, 40 + i);
    Image img(p.w, p.h);
    for (size_t k = 0; k < size_t(p.w) * p.h; ++k)
      for (int c = 0; c < 3; ++c) img.plane(c)[k] = p.rgb[k * 3 + c] / 255.f;
    write_image(dir / ("sub/photo" + std::to_string(i) + ".png"), img);
  }
  *n_evaluation = 0;
  const fs::path shared = occ::testing::shared_data_dir();
  if (!shared.empty())
    for (const auto& e : fs::recursive_directory_iterator(shared)) {
      const std::string ext = e.path().extension().string();
      if (!e.is_regular_file() || (ext != ".png" && ext != ".ppm" && ext != ".jpg")) continue;
      fs::copy_file(e.path(), dir / ("renamed" + std::to_string((*n_evaluation)++) + ext));
    }
  return dir;
}

TEST(PhotoExclusion, EveryEvaluationImageIsOnTheList) {
  OCCFLOW_REQUIRE_DATA("middlebury");
  size_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(occ::testing::shared_data_dir())) {
    const std::string ext = e.path().extension().string();
    if (!e.is_regular_file() || (ext != ".png" && ext != ".ppm" && ext != ".jpg")) continue;
    EXPECT_NE(find_excluded(sha256_file(e.path())), nullptr)
        << e.path() << " is evaluation material but not on the exclusion list";
    ++n;
  }
  EXPECT_GE(n, 20u);
  EXPECT_EQ(excluded_images().size(), 33u);
  for (const ExcludedImage& e : excluded_images()) EXPECT_EQ(std::string(e.sha256).size(), 64u);
}

TEST(PhotoExclusion, TheLibraryRefusesEvaluationImagesByContent) {
  size_t n_eval = 0;
  const fs::path dir = write_photo_folder(&n_eval);
  const PhotoLibrary lib = load_photo_library(dir);
  ASSERT_EQ(lib.photos.size(), 2u);
  EXPECT_EQ(lib.names[0], "sub/photo0.png");
  EXPECT_EQ(lib.refused.size(), n_eval);
  for (const std::string& r : lib.refused)
    EXPECT_NE(r.find("evaluation material"), std::string::npos);
  if (n_eval == 0) std::printf("shared data absent: only the generated photos were checked\n");
}

TEST(PhotoExclusion, FetchedPhotosHoldNoEvaluationImage) {
  const char* home = std::getenv("HOME");
  const fs::path dir = std::getenv("OCCFLOW_PHOTO_DIR")
                           ? fs::path(std::getenv("OCCFLOW_PHOTO_DIR"))
                           : fs::path(home ? home : "/root") / ".cache/occflow/photos";
  if (!fs::is_directory(dir)) GTEST_SKIP() << dir << " not fetched (scripts/fetch_photos.sh)";
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) {
      EXPECT_EQ(find_excluded(sha256_file(e.path())), nullptr) << e.path();
    }
}

TEST(Layered, WritesADatasetAndRefusesBadInput) {
  size_t n_eval = 0;
  const fs::path photos = write_photo_folder(&n_eval);
  const fs::path out = occ::testing::temp_dir("layered");
  const std::string bin = occ::testing::occflow_binary();
  const std::string cmd = bin + " layered --photos " + photos.string() + " --out " + out.string() +
                          " --count 3 --size 64x96 --seed 4 --layers 1-2 --blur 1 > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  auto ds = open_dataset("synth", out);
  ASSERT_EQ(ds->size(), 3u);
  const Sample s = ds->get(1);
  EXPECT_EQ(s.img1.w, 96);
  EXPECT_EQ(s.img1.h, 64);
  ASSERT_TRUE(s.flow && s.flow_b && s.occ && s.occ_b && s.oof);
  EXPECT_TRUE(fs::exists(out / "layered.json"));
  // The same seed writes the same files.
  const fs::path again = occ::testing::temp_dir("layered2");
  const std::string cmd2 = bin + " layered --photos " + photos.string() + " --out " +
                           again.string() +
                           " --count 3 --size 64x96 --seed 4 --layers 1-2 --blur 1 --threads 1 "
                           "> /dev/null";
  ASSERT_EQ(std::system(cmd2.c_str()), 0);
  auto read = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  EXPECT_EQ(read(out / "data/00002_img2.ppm"), read(again / "data/00002_img2.ppm"));
  EXPECT_EQ(read(out / "data/00003_flow.flo"), read(again / "data/00003_flow.flo"));
  for (const std::string& bad : {std::string(" --photos /nonexistent/photos"),
                                 " --photos " + photos.string() + " --size 8x8",
                                 " --photos " + photos.string() + " --layers 3-1"}) {
    const std::string c = bin + " layered --out " + out.string() + bad + " > /dev/null 2>&1";
    EXPECT_NE(std::system(c.c_str()), 0) << bad;
  }
}

}  // namespace
