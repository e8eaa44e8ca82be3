// The note `occflow train` prints on a CPU device: `--ranks N`, one rank a core, only where
// that layout is possible (2+ cores, a batch the ranks split evenly).
#include <gtest/gtest.h>

#include <string>

#include "train/ranks.h"

namespace occ::train {
namespace {

TEST(RankLayoutHint, NamesTheRanksOnACpuDevice) {
  // Thread ranks need no MPI, so the hint is given in every build.
  const std::string h = rank_layout_hint("cpu", 4, 2);
  EXPECT_NE(h.find("occflow train --ranks 2 "), std::string::npos) << h;
  EXPECT_NE(h.find("docs/TRAINING.md"), std::string::npos) << h;
  EXPECT_NE(rank_layout_hint("cpu", 12, 4).find("--ranks 4 "), std::string::npos);
}

TEST(RankLayoutHint, SilentWhereTheLayoutDoesNotApply) {
  EXPECT_EQ(rank_layout_hint("discrete", 4, 2), "");  // a GPU: one process is the way
  EXPECT_EQ(rank_layout_hint("integrated", 4, 2), "");
  EXPECT_EQ(rank_layout_hint("cpu", 4, 1), "");  // one core
  EXPECT_EQ(rank_layout_hint("cpu", 3, 2), "");  // a batch 2 ranks cannot split
  EXPECT_EQ(rank_layout_hint("cpu", 6, 4), "");
}

}  // namespace
}  // namespace occ::train
