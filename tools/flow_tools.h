#pragma once
// Helpers shared by `occflow infer` and `occflow eval`: data:: <-> net:: conversions and a
// progress bar on stderr.
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "data/types.h"
#include "net/inference.h"

namespace occ::tools {

inline net::ImageView view(const data::Image& img) {
  return {img.w, img.h, img.data.data()};
}

// A planar 2 x h x w prediction as a FlowField (every pixel valid).
inline data::FlowField to_flow(int w, int h, const std::vector<float>& planar) {
  data::FlowField f(w, h);
  f.data = planar;
  return f;
}

inline data::Mask to_mask(int w, int h, const std::vector<uint8_t>& m) {
  data::Mask out(w, h);
  out.data = m;
  return out;
}

// "[#######.........]  7/16 pairs  0.42 s/pair  eta 4 s" on stderr, redrawn in place on a
// terminal; elsewhere (a log file) one line per 10 % so logs stay short.
class Progress {
 public:
  Progress(size_t total, std::string what)
      : total_(total),
        what_(std::move(what)),
        tty_(isatty(fileno(stderr))),
        t0_(std::chrono::steady_clock::now()) {}
  // extra: appended to the line (e.g. "loss 0.1234").
  void update(size_t done, const std::string& extra = "") {
    double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    double per = done ? el / double(done) : 0.0;
    const int width = 30;
    int fill = total_ ? int(double(width) * double(done) / double(total_)) : width;
    std::string bar = std::string(size_t(fill), '#') + std::string(size_t(width - fill), '.');
    std::string line = fmt::format("[{}] {}/{} {}  {:.2f} s/{}  eta {:.0f} s{}{}", bar, done,
                                   total_, what_, per, what_.empty() ? "item" : singular(),
                                   per * double(total_ - done), extra.empty() ? "" : "  ", extra);
    if (tty_) {
      fmt::print(stderr, "\r{}", line);
      if (done == total_) fmt::print(stderr, "\n");
    } else {
      size_t step = std::max<size_t>(1, total_ / 10);
      if (done == total_ || done % step == 0) fmt::print(stderr, "{}\n", line);
    }
    std::fflush(stderr);
    last_ = done;
  }
  // Ends a bar that stopped short of its total (an early stop): the line is kept.
  void finish() {
    if (tty_ && last_ != total_) fmt::print(stderr, "\n");
  }

 private:
  std::string singular() const {
    return what_.size() > 1 && what_.back() == 's' ? what_.substr(0, what_.size() - 1) : what_;
  }
  size_t total_, last_ = 0;
  std::string what_;
  bool tty_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace occ::tools
