#include "engine/optim/grad_stats.h"

#include <algorithm>
#include <cmath>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/transfer.h"

namespace occ::optim {
namespace {

constexpr uint32_t kGroup = 256;     // invocations per workgroup of grad_stats_partial
constexpr uint32_t kPerThread = 64;  // elements each invocation sums (loop-limit safe)

}  // namespace

GradStats::GradStats(Arena& arena, uint64_t floats)
    : floats_(floats), groups_(ops::groups(floats, kGroup * kPerThread)) {
  partial_ = arena.tensor(Shape{1, 1, 1, int(std::max<uint32_t>(groups_, 1))});
  stats_ = arena.tensor(Shape{1, 1, 1, 2});
}

void GradStats::record(Recorder& rec, const Tensor& grads) const {
  Context& ctx = rec.context();
  struct {
    uint32_t n, per_thread;
  } spc{uint32_t(floats_), kPerThread};
  rec.dispatch(ctx.kernels().get(engine_shaders()["grad_stats_partial"], 2),
               {in(grads), out(partial_)}, spc, groups_);
  struct {
    uint32_t parts;
  } fpc{groups_};
  rec.dispatch(ctx.kernels().get(engine_shaders()["grad_stats_final"], 2),
               {in(partial_), out(stats_)}, fpc, 1);
}

bool GradStats::finite(Context& ctx) const {
  return download(ctx, stats_)[1] != 0.0f;
}

double GradStats::norm(Context& ctx) const {
  return std::sqrt(double(download(ctx, stats_)[0]));
}

}  // namespace occ::optim
