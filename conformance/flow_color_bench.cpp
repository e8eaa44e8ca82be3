// Bench: the flow colour coding at Sintel's size (1024x436): 2 floats in, 3 floats out.
#include "conformance/bench.h"
#include "engine/runtime/transfer.h"
#include "viz/flow_color.h"

namespace occ::conf {

OCCFLOW_BENCH_SUITE(flow_color) {
  Shape s{1, 2, 436, 1024};
  Tensor f = run.arena().tensor(s), y = run.arena().tensor({1, 3, s.h, s.w});
  std::vector<float> host(size_t(s.numel()));
  for (size_t i = 0; i < host.size(); ++i)
    host[i] = float(int(i * 2654435761u % 4001) - 2000) * 0.01f;
  upload(run.ctx(), f, host);
  nlohmann::json p = {{"batch", s.n}, {"h", s.h}, {"w", s.w}};
  Recorder rec(run.ctx());
  viz::flow_color(rec, f, Tensor(), y, 15.0f);
  run.add("flow_color", "forward", p, run.time(rec), -1, 4.0 * (2 + 3) * s.hw());
}

}  // namespace occ::conf
