// Replays each libFuzzer target's entry function (the very fuzz/*.cpp sources) on its seed
// corpus plus a few thousand deterministic mutations: bit flips, truncations, size-field
// edits, insertions. The entry functions swallow only their parser's own error (DataError,
// FileError, ConfigError), so any other exception fails here and a crash takes the test down.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "base/rng.h"
#include "data/io_util.h"
#include "tests/common/test_data.h"

#define OCCFLOW_FUZZ_NO_MAIN
#include "fuzz/fuzz_flo.cpp"
#include "fuzz/fuzz_image.cpp"
#include "fuzz/fuzz_kitti_png.cpp"
#include "fuzz/fuzz_safetensors.cpp"
#include "fuzz/fuzz_train_config.cpp"

namespace {
namespace fs = std::filesystem;
using occ::Rng;

fs::path corpus_dir(const std::string& target) {
  const char* src = std::getenv("OCCFLOW_SOURCE_DIR");
  fs::path root =
      src ? fs::path(src) : fs::path(__FILE__).parent_path().parent_path().parent_path();
  return root / "fuzz" / "corpus" / target;
}

void put32(std::vector<uint8_t>& b, size_t off, uint32_t v, bool big_endian) {
  if (off + 4 > b.size()) return;
  for (int k = 0; k < 4; ++k) b[off + k] = uint8_t(v >> (big_endian ? 24 - 8 * k : 8 * k));
}

std::vector<uint8_t> mutate(const std::vector<uint8_t>& in, Rng& rng) {
  std::vector<uint8_t> b = in;
  static const uint32_t sizes[] = {0u,     1u,     0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u,
                                   32768u, 32769u, 65535u,      4097u,       3u};
  auto pos = [&] { return size_t(rng.uniform_int(0, int64_t(b.size()) - 1)); };
  const int kind = int(rng.uniform_int(0, 5));
  if (kind == 0 && !b.empty()) {  // bit flips
    for (int k = int(rng.uniform_int(1, 8)); k > 0; --k)
      b[pos()] ^= uint8_t(1u << rng.uniform_int(0, 7));
  } else if (kind == 1) {  // truncation
    b.resize(size_t(rng.uniform_int(0, int64_t(b.size()))));
  } else if (kind ==
             2) {  // size fields: .flo (LE at 4, 8), PNG IHDR (BE at 16, 20), BMP (LE at 18, 22)
    static const size_t offs[] = {4, 8, 16, 20, 18, 22};
    const size_t off = offs[rng.uniform_int(0, 5)];
    const uint32_t v = rng.bernoulli(0.7) ? sizes[rng.uniform_int(0, 9)] : uint32_t(rng.next());
    put32(b, off, v, off == 16 || off == 20);
  } else if (kind == 3) {  // random byte overwrites
    for (int k = int(rng.uniform_int(1, 16)); k > 0 && !b.empty(); --k)
      b[pos()] = uint8_t(rng.next());
  } else if (kind == 4) {  // insert or delete a run
    const size_t at = size_t(rng.uniform_int(0, int64_t(b.size())));
    if (rng.bernoulli(0.5)) {
      b.insert(b.begin() + long(at), size_t(rng.uniform_int(1, 64)), uint8_t(rng.next()));
    } else if (at < b.size()) {
      const size_t end = std::min(b.size(), at + size_t(rng.uniform_int(1, 64)));
      b.erase(b.begin() + long(at), b.begin() + long(end));
    }
  } else {  // garbage appended
    for (int k = int(rng.uniform_int(1, 100)); k > 0; --k) b.push_back(uint8_t(rng.next()));
  }
  return b;
}

// libpng / OpenCV report corrupt input on stderr; keep thousands of such lines out of the log.
struct QuietStderr {
  int saved = dup(2);
  QuietStderr() {
    int null = open("/dev/null", O_WRONLY);
    dup2(null, 2);
    close(null);
  }
  ~QuietStderr() {
    dup2(saved, 2);
    close(saved);
  }
};

void replay(const std::string& target, int (*entry)(const uint8_t*, size_t), int mutations) {
  const fs::path dir = corpus_dir(target);
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());  // directory order is not fixed
  std::vector<std::vector<uint8_t>> seeds;
  for (const auto& f : files) seeds.push_back(occ::data::read_bytes(f));
  ASSERT_FALSE(seeds.empty());
  Rng rng(occ::derive_seed(1234, target.size(), uint64_t(target[0])));
  QuietStderr quiet;
  int runs = 0;
  for (const auto& s : seeds) {
    EXPECT_NO_THROW(entry(s.data(), s.size()));
    ++runs;
  }
  for (int i = 0; i < mutations; ++i) {
    auto m = mutate(seeds[size_t(i) % seeds.size()], rng);
    if (i % 3 == 2) m = mutate(m, rng);  // stacked mutations reach further
    try {
      entry(m.data(), m.size());
    } catch (const std::exception& e) {
      ADD_FAILURE() << target << " mutation " << i
                    << ": exception other than the parser's own error: " << e.what();
    }
    ++runs;
  }
  EXPECT_EQ(runs, int(seeds.size()) + mutations);
}

TEST(Fuzz, FloCorpusAndMutations) {
  replay("flo", occ::fuzz::fuzz_flo, 4000);
}
TEST(Fuzz, KittiPngCorpusAndMutations) {
  replay("kitti_png", occ::fuzz::fuzz_kitti_png, 3000);
}
TEST(Fuzz, ImageCorpusAndMutations) {
  replay("image", occ::fuzz::fuzz_image, 3000);
}
TEST(Fuzz, SafetensorsCorpusAndMutations) {
  replay("safetensors", occ::fuzz::fuzz_safetensors, 4000);
}
TEST(Fuzz, TrainConfigCorpusAndMutations) {
  replay("train_config", occ::fuzz::fuzz_train_config, 3000);
}

}  // namespace
