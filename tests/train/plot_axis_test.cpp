// The training plots' ticks sit on round values: decades (with 2 and 5 on short ranges) on
// log axes, 1 / 2 / 5 x 10^k steps on linear ones; labels are the short decimal forms.
#include "train/plot_axis.h"

#include <gtest/gtest.h>

#include <cmath>

namespace occ::train {
namespace {

TEST(PlotAxis, LogTicksAreDecadesOnLongRanges) {
  std::vector<double> t = log_ticks(0.001, 10);
  ASSERT_EQ(t.size(), 5u);
  const double want[] = {0.001, 0.01, 0.1, 1, 10};
  for (size_t i = 0; i < t.size(); ++i) EXPECT_NEAR(t[i], want[i], 1e-12 * want[i]);
  EXPECT_EQ(tick_label(t[0]), "0.001");
  EXPECT_EQ(tick_label(t[2]), "0.1");
  EXPECT_EQ(tick_label(t[3]), "1");
}

TEST(PlotAxis, LogTicksOnShortRangesAdd2And5) {
  std::vector<double> t = log_ticks(0.02, 1);
  const double want[] = {0.02, 0.05, 0.1, 0.2, 0.5, 1};
  ASSERT_EQ(t.size(), 6u);
  for (size_t i = 0; i < t.size(); ++i) EXPECT_NEAR(t[i], want[i], 1e-12);
}

TEST(PlotAxis, LinearTicksAreRoundSteps) {
  std::vector<double> t = linear_ticks(0, 230);
  ASSERT_GE(t.size(), 3u);
  const double step = t[1] - t[0];
  EXPECT_DOUBLE_EQ(step, 50.0);
  for (double v : t) EXPECT_DOUBLE_EQ(std::fmod(v, step), 0.0);
  std::vector<double> f = linear_ticks(1.37, 4.02);
  for (double v : f) EXPECT_NEAR(v * 2, std::round(v * 2), 1e-9) << v;  // 0.5 steps
  EXPECT_EQ(tick_label(0.30000000000000004), "0.3");
  EXPECT_EQ(tick_label(0.0), "0");
}

}  // namespace
}  // namespace occ::train
