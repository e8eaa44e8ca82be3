// Bench: conv2d forward, grad_input and grad_weight (with grad_bias) at the decoder's
// shapes: 3x3 64->64 and 128->128 at 96x96 and 48x48, batch 2, dilations 1 and 4, and the
// estimator's first conv 115->128 at 48x48, and the lite estimator's narrow last conv and
// flow prediction (16 and 2 output channels) at 32x32. Fused LReLU on (as in the network).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "conformance/bench.h"
#include "engine/ops/conv2d.h"
#include "engine/runtime/transfer.h"

namespace occ::conf {
namespace {

struct BenchCase {
  int cin, cout, hw, dilation, k = 3;
};

void bench_one(BenchRun& run, const BenchCase& c) {
  ops::Conv2dParams p{c.k, 1, c.dilation, true};
  const ops::Conv2dTuning& t = ops::conv2d_tuning(run.ctx());
  // OCCFLOW_BENCH_CONV_BATCH: another batch (the network runs 8 at level 4 of lite).
  const char* nb = std::getenv("OCCFLOW_BENCH_CONV_BATCH");
  const int n = nb && *nb ? std::max(1, std::atoi(nb)) : 2;
  Shape xs{n, c.cin, c.hw, c.hw}, ys{n, c.cout, p.out_size(c.hw), p.out_size(c.hw)};
  Arena& a = run.arena();
  Tensor x = a.tensor(xs), w = a.tensor(c.cout, c.cin, c.k, c.k), b = a.tensor(1, c.cout, 1, 1);
  Tensor y = a.tensor(ys), dy = a.tensor(ys), dx = a.tensor(xs);
  Tensor dw = a.tensor(c.cout, c.cin, c.k, c.k), db = a.tensor(1, c.cout, 1, 1);
  size_t ns = ops::conv2d_grad_weight_scratch_floats(xs, c.cout, p, t);
  ns = std::max(ns, ops::conv2d_forward_scratch_floats(xs, c.cout, p, t));
  ns = std::max(ns, ops::conv2d_grad_input_scratch_floats(xs, c.cout, p, t));
  Tensor scratch = a.tensor(1, 1, 1, int(ns));
  fill(run.ctx(), x, 0.5f);
  fill(run.ctx(), w, 0.01f);
  fill(run.ctx(), b, -0.1f);
  fill(run.ctx(), dy, 0.25f);
  nlohmann::json params = {
      {"cin", c.cin},           {"cout", c.cout}, {"k", p.k},  {"stride", p.stride},
      {"dilation", p.dilation}, {"batch", n},     {"h", c.hw}, {"w", c.hw}};
  const double flops = 2.0 * double(ys.numel()) * c.cin * p.k * p.k;
  // OCCFLOW_BENCH_CONV_PASS=forward|grad_input|grad_weight: that pass only (profiling).
  const char* only = std::getenv("OCCFLOW_BENCH_CONV_PASS");
  auto want = [&](const char* pass) { return !only || std::string(only) == pass; };
  if (want("forward")) {
    Recorder rec(run.ctx());
    ops::conv2d_forward(rec, x, w, b, y, p, t, scratch);
    run.add("conv2d", "forward", params, run.time(rec), flops);
  }
  if (want("grad_input")) {
    Recorder rec(run.ctx());
    ops::conv2d_grad_input(rec, dy, y, w, dx, p, t, false, scratch);
    run.add("conv2d", "grad_input", params, run.time(rec), flops);
  }
  if (want("grad_weight")) {
    Recorder rec(run.ctx());
    ops::conv2d_grad_weight(rec, dy, y, x, dw, db, p, t, false, scratch);
    run.add("conv2d", "grad_weight", params, run.time(rec), flops);
  }
  a.reset();
}

}  // namespace

OCCFLOW_BENCH_SUITE(conv2d) {
  std::vector<BenchCase> cases;
  // OCCFLOW_BENCH_CONV="cin:cout:hw:dilation[:k],...": these shapes instead (a tuning aid).
  if (const char* e = std::getenv("OCCFLOW_BENCH_CONV")) {
    for (const char* s = e; *s;) {
      BenchCase c{};
      int used = 0;
      if (std::sscanf(s, "%d:%d:%d:%d%n", &c.cin, &c.cout, &c.hw, &c.dilation, &used) != 4)
        throw std::invalid_argument(
            std::string("OCCFLOW_BENCH_CONV: expected cin:cout:hw:dilation[:k], got ") + s);
      s += used;
      if (*s == ':' && std::sscanf(s, ":%d%n", &c.k, &used) == 1) s += used;
      cases.push_back(c);
      if (*s == ',') ++s;
    }
  } else if (run.quick()) {
    cases = {{64, 64, 48, 1}, {115, 128, 48, 1}};
  } else {
    for (int ch : {64, 128})
      for (int hw : {96, 48})
        for (int d : {1, 4}) cases.push_back({ch, ch, hw, d});
    cases.push_back({115, 128, 48, 1});
    // The lite estimator's last dense conv and its flow prediction (2 output channels).
    cases.push_back({291, 16, 32, 1});
    cases.push_back({339, 2, 32, 1});
  }
  for (const BenchCase& c : cases) bench_one(run, c);
}

}  // namespace occ::conf
