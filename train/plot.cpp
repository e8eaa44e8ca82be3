#include "train/plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "train/chart.h"
#include "train/run_log.h"

namespace occ::train {

std::vector<std::filesystem::path> plot_log(const std::filesystem::path& log,
                                            const std::filesystem::path& prefix) {
  std::vector<Series> loss = {{"total", {0, 0, 0}, {}},
                              {"photo", {200, 80, 0}, {}},
                              {"lambda_c x census", {0, 150, 0}, {}},
                              {"inpaint", {0, 0, 200}, {}},
                              {"lambda_s x smooth", {160, 0, 160}, {}}};
  std::vector<Series> val = {{"EPE all", {0, 0, 0}, {}},
                             {"EPE noc", {200, 80, 0}, {}},
                             {"EPE occ", {0, 0, 200}, {}},
                             {"EPE out of frame", {0, 150, 0}, {}}};
  std::vector<Series> frame = {{"out of frame", {0, 0, 200}, {}}};
  double zero_epe = NAN;
  int train_records = 0;
  for_each_record(log, [&](const nlohmann::json& j) {
    std::string type = j.value("type", "");
    double step = j.value("step", 0.0);
    auto num = [&](const char* k) {
      return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan("");
    };
    if (type == "train") {
      ++train_records;
      loss[0].pts.push_back({step, num("loss")});
      loss[1].pts.push_back({step, num("photo")});
      loss[2].pts.push_back({step, num("census_weighted")});
      loss[3].pts.push_back({step, num("inpaint")});
      loss[4].pts.push_back({step, num("smooth_weighted")});
      frame[0].pts.push_back({step, num("out_of_frame")});
    } else if (type == "val") {
      val[0].pts.push_back({step, num("epe")});
      val[1].pts.push_back({step, num("epe_noc")});
      val[2].pts.push_back({step, num("epe_occ")});
      val[3].pts.push_back({step, num("epe_oof")});
      if (std::isfinite(num("zero_epe"))) zero_epe = num("zero_epe");  // one set: a constant
    }
  });
  if (!train_records)
    throw std::runtime_error(fmt::format("{}: no training records to plot", log.string()));
  std::vector<std::filesystem::path> out;
  std::filesystem::path lp = prefix.string() + "_loss.png";
  draw_chart(lp, "training loss terms (log scale)", loss, {}, Axis{true}, "loss");
  out.push_back(lp);
  if (!val[0].pts.empty()) {
    std::filesystem::path vp = prefix.string() + "_val.png";
    draw_chart(vp, "validation end-point error", val,
               {{"zero-flow EPE", {150, 150, 150}, zero_epe}}, Axis{false}, "EPE (px)");
    out.push_back(vp);
  }
  const bool any_frame = std::any_of(frame[0].pts.begin(), frame[0].pts.end(),
                                     [](auto p) { return std::isfinite(p.second); });
  if (any_frame) {
    std::filesystem::path fp = prefix.string() + "_frame.png";
    draw_chart(fp, "warped pixels sampling outside the raw frame (BDW)", frame,
               {{"warning level", {0, 140, 255}, 0.5}}, Axis{false, 0.0, 1.0}, "fraction");
    out.push_back(fp);
  }
  return out;
}

}  // namespace occ::train
