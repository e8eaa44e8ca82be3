#include "engine/graph.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "engine/arena.h"
#include "engine/context.h"
#include "engine/error.h"
#include "engine/kernel.h"
#include "engine/memory_plan.h"
#include "engine/ops/elementwise.h"
#include "engine/ops/op_util.h"
#include "engine/transfer.h"

namespace occ {
namespace {

constexpr uint32_t kStatsGroup = 256;     // invocations per workgroup of grad_stats_partial
constexpr uint32_t kStatsPerThread = 64;  // elements each invocation sums (loop-limit safe)

void zero_buffer(Context& ctx, Buffer& b) {
  if (void* p = b.mapped()) {
    std::memset(p, 0, b.size());
    return;
  }
  VkCommandBuffer cb = ctx.begin_one_shot();
  vkCmdFillBuffer(cb, b.handle(), 0, VK_WHOLE_SIZE, 0);
  ctx.end_one_shot(cb);
}

}  // namespace

Graph::Graph(Context& ctx) : ctx_(ctx) {}
Graph::~Graph() = default;

int Graph::new_base(Shape s, Kind k, const std::string& name) {
  if (s.n <= 0 || s.c <= 0 || s.h <= 0 || s.w <= 0)
    throw std::invalid_argument(
        fmt::format("graph: tensor '{}' has an empty shape {}", name, s.str()));
  BaseInfo b;
  b.shape = s;
  b.kind = k;
  b.name = name;
  b.requires_grad = k == Kind::Parameter;
  bases_.push_back(std::move(b));
  return int(bases_.size()) - 1;
}

int Graph::new_value(int base, int n0, int c0, Shape s, bool no_grad) {
  values_.push_back({base, n0, c0, s, no_grad});
  return int(values_.size()) - 1;
}

Value Graph::input(const std::string& name, Shape s) {
  if (names_.count(name)) throw std::invalid_argument("graph: duplicate name '" + name + "'");
  int b = new_base(s, Kind::Input, name);
  Value v{new_value(b, 0, 0, s)};
  names_[name] = v.id;
  return v;
}

Value Graph::parameter(const std::string& name, Shape s, std::vector<int64_t> dims) {
  if (dims.empty()) dims = {s.n, s.c, s.h, s.w};
  int64_t count = 1;
  for (int64_t d : dims) count *= d;
  if (count != s.numel())
    throw std::invalid_argument("graph: parameter '" + name + "' dims do not match its shape");
  if (names_.count(name)) throw std::invalid_argument("graph: duplicate name '" + name + "'");
  int b = new_base(s, Kind::Parameter, name);
  Value v{new_value(b, 0, 0, s)};
  names_[name] = v.id;
  params_.push_back({name, v, {}, {}, {}, {}, std::move(dims)});
  return v;
}

Value Graph::tensor(Shape s, const std::string& name) {
  int b = new_base(s, Kind::Activation, name);
  return Value{new_value(b, 0, 0, s)};
}

const Shape& Graph::shape(Value v) const {
  return values_.at(v.id).shape;
}

Value Graph::slice_channels(Value v, int c0, int count) {
  const ValueInfo vi = values_.at(v.id);
  if (c0 < 0 || count <= 0 || c0 + count > vi.shape.c)
    throw std::out_of_range(
        fmt::format("graph: channel slice [{}, {}) of {}", c0, c0 + count, vi.shape.str()));
  Shape s = vi.shape;
  s.c = count;
  return Value{new_value(vi.base, vi.n0, vi.c0 + c0, s, vi.no_grad)};
}

Value Graph::slice_batch(Value v, int n0, int count) {
  const ValueInfo vi = values_.at(v.id);
  if (n0 < 0 || count <= 0 || n0 + count > vi.shape.n)
    throw std::out_of_range(
        fmt::format("graph: batch slice [{}, {}) of {}", n0, n0 + count, vi.shape.str()));
  Shape s = vi.shape;
  s.n = count;
  return Value{new_value(vi.base, vi.n0 + n0, vi.c0, s, vi.no_grad)};
}

Value Graph::stop_gradient(Value v) {
  const ValueInfo vi = values_.at(v.id);
  return Value{new_value(vi.base, vi.n0, vi.c0, vi.shape, true)};
}

void Graph::keep(Value v, const std::string& name) {
  if (names_.count(name)) throw std::invalid_argument("graph: duplicate name '" + name + "'");
  names_[name] = v.id;
  bases_[values_.at(v.id).base].keep = true;
}

void Graph::segment(const std::string& name) {
  segment_ = name;
}

void Graph::add(OpDef op) {
  if (has_backward_) throw std::logic_error("graph: ops added after backward()");
  if (!op.forward) throw std::invalid_argument("graph: op '" + op.name + "' has no forward");
  for (Value v : op.inputs)
    if (!v.valid() || v.id >= int(values_.size()))
      throw std::invalid_argument("graph: op '" + op.name + "' has an invalid input");
  for (Value v : op.outputs) {
    if (!v.valid() || v.id >= int(values_.size()))
      throw std::invalid_argument("graph: op '" + op.name + "' has an invalid output");
    Kind k = bases_[values_[v.id].base].kind;
    if (k != Kind::Activation)
      throw std::invalid_argument("graph: op '" + op.name + "' writes an input or parameter");
  }
  Node n{std::move(op), segment_, false};
  if (n.op.backward)
    for (Value v : n.op.inputs)
      if (!values_[v.id].no_grad && bases_[values_[v.id].base].requires_grad)
        n.has_grad_path = true;
  if (n.has_grad_path)
    for (Value v : n.op.outputs) bases_[values_[v.id].base].requires_grad = true;
  nodes_.push_back(std::move(n));
  Step st{Step::Forward, int(nodes_.size()) - 1, segment_, {}, {}, {}, -1, 0};
  steps_.push_back(st);
}

int Graph::grad_value(int value) {
  const ValueInfo vi = values_[value];
  BaseInfo& b = bases_[vi.base];
  if (b.grad < 0) {
    Kind k = b.kind == Kind::Parameter ? Kind::ParamGrad : Kind::Gradient;
    Shape s = b.shape;
    std::string name = "grad." + b.name;
    int g = new_base(s, k, name);
    bases_[vi.base].grad = g;  // (new_base may reallocate bases_)
    bases_[g].written.assign(size_t(s.n) * s.c, 0);
  }
  int g = bases_[vi.base].grad;
  return new_value(g, vi.n0, vi.c0, vi.shape);
}

bool Graph::grad_written(int gv, bool* partial) const {
  const ValueInfo& vi = values_[gv];
  const BaseInfo& b = bases_[vi.base];
  size_t on = 0, total = 0;
  for (int n = vi.n0; n < vi.n0 + vi.shape.n; ++n)
    for (int c = vi.c0; c < vi.c0 + vi.shape.c; ++c, ++total)
      on += b.written[size_t(n) * b.shape.c + c];
  *partial = on > 0 && on < total;
  return on == total;
}

bool Graph::claim_grad(int gv, const std::string& segment) {
  const ValueInfo vi = values_[gv];
  BaseInfo& b = bases_[vi.base];
  size_t on = 0, total = 0;
  for (int n = vi.n0; n < vi.n0 + vi.shape.n; ++n)
    for (int c = vi.c0; c < vi.c0 + vi.shape.c; ++c, ++total)
      on += b.written[size_t(n) * b.shape.c + c];
  if (on == 0) {
    for (int n = vi.n0; n < vi.n0 + vi.shape.n; ++n)
      for (int c = vi.c0; c < vi.c0 + vi.shape.c; ++c) b.written[size_t(n) * b.shape.c + c] = 1;
    return false;
  }
  if (on < total) ensure_grad_defined(gv, segment);  // zero what nobody wrote, then add
  return true;
}

void Graph::backward(Value loss) {
  if (has_backward_) throw std::logic_error("graph: backward() called twice");
  if (shape(loss).numel() != 1)
    throw std::invalid_argument("graph: backward() needs a 1-element loss, got " +
                                shape(loss).str());
  if (!bases_[values_[loss.id].base].requires_grad)
    throw std::invalid_argument("graph: the loss does not depend on any parameter");
  has_backward_ = true;
  int g = grad_value(loss.id);
  claim_grad(g, "backward");
  steps_.push_back({Step::Fill, -1, "backward", {}, {}, {}, g, 1.0f});

  for (int ni = int(nodes_.size()) - 1; ni >= 0; --ni) {
    Node& node = nodes_[ni];
    if (!node.has_grad_path) continue;
    std::string seg = "backward " + node.segment;
    bool any = false;
    for (Value o : node.op.outputs) {
      const BaseInfo& b = bases_[values_[o.id].base];
      if (b.grad < 0) continue;
      int gv = grad_value(o.id);
      bool partial = false;
      if (grad_written(gv, &partial) || partial) any = true;
    }
    if (!any) continue;  // nothing flowed back into this op: its gradient is zero
    Step st{Step::Backward, ni, seg, {}, {}, {}, -1, 0};
    for (Value o : node.op.outputs) {
      int gv = grad_value(o.id);
      ensure_grad_defined(gv, seg);
      st.grad_out.push_back(gv);
    }
    for (size_t i = 0; i < node.op.inputs.size(); ++i) {
      const ValueInfo vi = values_[node.op.inputs[i].id];
      if (vi.no_grad || !bases_[vi.base].requires_grad) {
        st.grad_in.push_back(-1);
        st.accumulate.push_back(false);
        continue;
      }
      for (size_t j = 0; j < i; ++j) {
        const ValueInfo vj = values_[node.op.inputs[j].id];
        bool overlap = vj.base == vi.base && vj.c0 < vi.c0 + vi.shape.c &&
                       vi.c0 < vj.c0 + vj.shape.c && vj.n0 < vi.n0 + vi.shape.n &&
                       vi.n0 < vj.n0 + vj.shape.n;
        if (overlap && st.grad_in[j] >= 0)
          throw std::invalid_argument("graph: op '" + node.op.name +
                                      "' reads one tensor through two inputs that need gradients");
      }
      int gv = grad_value(node.op.inputs[i].id);
      st.accumulate.push_back(claim_grad(gv, seg));
      st.grad_in.push_back(gv);
    }
    steps_.push_back(st);
  }
  // Parameters no op reached get zero gradients.
  for (auto& p : params_) ensure_grad_defined(grad_value(p.value.id), "backward");
}

void Graph::ensure_grad_defined(int gv, const std::string& segment) {
  const ValueInfo vi = values_[gv];
  for (int n = vi.n0; n < vi.n0 + vi.shape.n; ++n)
    for (int c = vi.c0; c < vi.c0 + vi.shape.c; ++c) {
      auto& w = bases_[vi.base].written[size_t(n) * bases_[vi.base].shape.c + c];
      if (w) continue;
      w = 1;
      int plane = new_value(vi.base, n, c, Shape{1, 1, vi.shape.h, vi.shape.w});
      steps_.push_back({Step::Fill, -1, segment, {}, {}, {}, plane, 0.0f});
    }
}

void Graph::touch(int value, int step) {
  BaseInfo& b = bases_[values_[value].base];
  b.first = std::min(b.first, step);
  b.last = std::max(b.last, step);
}

Tensor Graph::view_tensor(int value) const {
  const ValueInfo& vi = values_[value];
  const BaseInfo& b = bases_[vi.base];
  return b.tensor.batch(vi.n0, vi.shape.n).channels(vi.c0, vi.shape.c);
}

void Graph::compile() {
  if (recorder_) throw std::logic_error("graph: compile() called twice");
  // Scratch bases, one per node and pass.
  std::vector<std::vector<int>> fwd_scratch(nodes_.size()), bwd_scratch(nodes_.size());
  for (size_t i = 0; i < nodes_.size(); ++i) {
    for (Shape s : nodes_[i].op.forward_scratch)
      fwd_scratch[i].push_back(
          new_value(new_base(s, Kind::Activation, nodes_[i].op.name + ".scratch"), 0, 0, s));
    if (has_backward_)
      for (Shape s : nodes_[i].op.backward_scratch)
        bwd_scratch[i].push_back(
            new_value(new_base(s, Kind::Activation, nodes_[i].op.name + ".bscratch"), 0, 0, s));
  }
  // Lifetimes over the schedule.
  for (size_t si = 0; si < steps_.size(); ++si) {
    const Step& st = steps_[si];
    int s = int(si);
    if (st.type == Step::Fill) {
      touch(st.fill_value, s);
      continue;
    }
    const Node& node = nodes_[st.node];
    for (Value v : node.op.inputs) touch(v.id, s);
    for (Value v : node.op.outputs) touch(v.id, s);
    for (int v : (st.type == Step::Forward ? fwd_scratch : bwd_scratch)[st.node]) touch(v, s);
    for (int v : st.grad_in)
      if (v >= 0) touch(v, s);
    for (int v : st.grad_out) touch(v, s);
  }

  const uint64_t align = std::max<uint64_t>(256, ctx_.limits().minStorageBufferOffsetAlignment);
  // Parameters: one buffer each for data, gradients and both Adam moments, same layout.
  uint64_t off = 0;
  std::vector<uint64_t> param_off;
  for (auto& p : params_) {
    param_off.push_back(off);
    uint64_t bytes = 4 * uint64_t(shape(p.value).numel());
    off += (bytes + align - 1) / align * align;
  }
  param_floats_ = std::max<uint64_t>(off / 4, 1);
  report_.parameters = 4 * param_floats_ * (adam_ ? 4 : 2);
  if (!params_.empty()) {
    param_buf_ =
        std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "parameters");
    grad_buf_ = std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "gradients");
    zero_buffer(ctx_, *param_buf_);
    zero_buffer(ctx_, *grad_buf_);
    if (adam_) {
      m_buf_ = std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "adam.m");
      v_buf_ = std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "adam.v");
      zero_buffer(ctx_, *m_buf_);
      zero_buffer(ctx_, *v_buf_);
    }
  }
  for (size_t i = 0; i < params_.size(); ++i) {
    auto& p = params_[i];
    Shape s = shape(p.value);
    BaseInfo& b = bases_[values_[p.value.id].base];
    b.tensor = Tensor(param_buf_.get(), param_off[i], s);
    p.data = b.tensor;
    if (b.grad >= 0) {
      bases_[b.grad].tensor = Tensor(grad_buf_.get(), param_off[i], s);
      p.grad = bases_[b.grad].tensor;
    }
    if (adam_) {
      p.m = Tensor(m_buf_.get(), param_off[i], s);
      p.v = Tensor(v_buf_.get(), param_off[i], s);
    }
  }

  // Inputs and kept values persist; everything else shares one planned buffer.
  persistent_ = std::make_unique<Arena>(ctx_, MemoryKind::Device, "graph inputs");
  std::vector<PlanBlock> blocks;
  std::vector<int> block_base;
  for (size_t i = 0; i < bases_.size(); ++i) {
    BaseInfo& b = bases_[i];
    if (b.kind == Kind::Parameter || b.kind == Kind::ParamGrad) continue;
    if (b.kind == Kind::Input || b.keep) {
      b.tensor = persistent_->tensor(b.shape);
      report_.persistent += 4 * uint64_t(b.shape.numel());
      continue;
    }
    if (b.last < 0) continue;  // never used
    blocks.push_back({4 * uint64_t(b.shape.numel()), b.first, b.last, 0});
    block_base.push_back(int(i));
    report_.planned_naive += (4 * uint64_t(b.shape.numel()) + align - 1) / align * align;
  }
  report_.blocks = blocks.size();
  report_.planned_peak = plan_memory(blocks, align);
  if (report_.planned_peak > 0) {
    planned_ =
        std::make_unique<Buffer>(ctx_, report_.planned_peak, MemoryKind::Device, "activations");
    for (size_t k = 0; k < blocks.size(); ++k)
      bases_[block_base[k]].tensor =
          Tensor(planned_.get(), blocks[k].offset, bases_[block_base[k]].shape);
  }
  // Gradient statistics and the optimizer's per-step control block.
  uint32_t groups = ops::groups(param_floats_, kStatsGroup * kStatsPerThread);
  stats_partial_ = persistent_->tensor(Shape{1, 1, 1, int(std::max<uint32_t>(groups, 1))});
  stats_ = persistent_->tensor(Shape{1, 1, 1, 2});
  control_ = std::make_unique<Buffer>(ctx_, 64, MemoryKind::Host, "optimizer control");
  std::memset(control_->mapped(), 0, 64);

  // Keep scratch ids for recording.
  recorder_ = std::make_unique<Recorder>(ctx_);
  Recorder& rec = *recorder_;
  std::string current;
  for (const Step& st : steps_) {
    if (st.segment != current) {
      rec.segment(st.segment);
      current = st.segment;
    }
    if (st.type == Step::Fill) {
      ops::fill(rec, view_tensor(st.fill_value), st.fill);
      continue;
    }
    const Node& node = nodes_[st.node];
    NodeIO io;
    for (Value v : node.op.inputs) io.ins.push_back(view_tensor(v.id));
    for (Value v : node.op.outputs) io.outs.push_back(view_tensor(v.id));
    for (int v : (st.type == Step::Forward ? fwd_scratch : bwd_scratch)[st.node])
      io.scratches.push_back(view_tensor(v));
    if (st.type == Step::Forward) {
      node.op.forward(rec, io);
      continue;
    }
    for (int v : st.grad_out) io.grad_outs.push_back(view_tensor(v));
    for (size_t i = 0; i < st.grad_in.size(); ++i)
      io.grad_ins.push_back(st.grad_in[i] >= 0 ? view_tensor(st.grad_in[i]) : Tensor());
    io.accumulates = st.accumulate;
    node.op.backward(rec, io);
  }
  if (has_backward_ && param_buf_) record_optimizer(rec);
  rec.finish();
}

Tensor Graph::all_params() const {
  return param_buf_ ? Tensor(param_buf_.get(), 0, Shape{1, 1, 1, int(param_floats_)}) : Tensor();
}
Tensor Graph::all_grads() const {
  return grad_buf_ ? Tensor(grad_buf_.get(), 0, Shape{1, 1, 1, int(param_floats_)}) : Tensor();
}

void Graph::record_optimizer(Recorder& rec) {
  rec.segment("optimizer");
  Tensor grads = all_grads();
  struct StatsPC {
    uint32_t n, per_thread;
  } spc{uint32_t(param_floats_), kStatsPerThread};
  uint32_t groups = ops::groups(param_floats_, kStatsGroup * kStatsPerThread);
  rec.dispatch(ctx_.kernels().get("grad_stats_partial", 2), {in(grads), out(stats_partial_)}, spc,
               groups);
  struct FinalPC {
    uint32_t parts;
  } fpc{groups};
  rec.dispatch(ctx_.kernels().get("grad_stats_final", 2), {in(stats_partial_), out(stats_)}, fpc,
               1);
  if (!adam_) return;
  Tensor control(control_.get(), 0, Shape{1, 1, 1, 16});
  struct AdamPC {
    uint32_t n;
  } apc{uint32_t(param_floats_)};
  rec.dispatch(ctx_.kernels().get("adam", 6),
               {out(all_params()), in(grads), out(Tensor(m_buf_.get(), 0, grads.shape())),
                out(Tensor(v_buf_.get(), 0, grads.shape())), in(stats_), in(control)},
               apc, ops::groups(param_floats_, 256));
}

void Graph::run() {
  if (!recorder_) throw std::logic_error("graph: run() before compile()");
  if (adam_ && control_) {
    // The recorded Adam dispatch reads this step's hyperparameters from the control block.
    uint64_t t = adam_t_ + 1;
    double bc1 = 1.0 - std::pow(double(adam_->beta1), double(t));
    double bc2 = 1.0 - std::pow(double(adam_->beta2), double(t));
    float c[16] = {};
    c[0] = lr_;
    c[1] = adam_->beta1;
    c[2] = adam_->beta2;
    c[3] = adam_->eps;
    c[4] = adam_->weight_decay;
    c[5] = float(double(lr_) / bc1);  // step size
    c[6] = float(std::sqrt(bc2));
    c[7] = lr_ > 0 ? 1.0f : 0.0f;
    std::memcpy(control_->mapped(), c, sizeof c);
  }
  recorder_->run();
  if (adam_ && lr_ > 0 && last_step_finite()) ++adam_t_;
}

bool Graph::last_step_finite() const {
  if (!stats_.defined() || !has_backward_ || !param_buf_) return true;
  auto s = download(ctx_, stats_);
  return s[1] != 0.0f;
}

double Graph::last_grad_norm() const {
  if (!stats_.defined() || !has_backward_ || !param_buf_) return 0;
  auto s = download(ctx_, stats_);
  return std::sqrt(double(s[0]));
}

Tensor Graph::tensor_of(Value v) const {
  return view_tensor(v.id);
}

Tensor Graph::grad_of(Value v) const {
  const ValueInfo& vi = values_.at(v.id);
  int g = bases_[vi.base].grad;
  if (g < 0 || !bases_[g].tensor.defined()) return {};
  return bases_[g].tensor.batch(vi.n0, vi.shape.n).channels(vi.c0, vi.shape.c);
}

Tensor Graph::named(const std::string& name) const {
  auto it = names_.find(name);
  if (it == names_.end()) throw std::invalid_argument("graph: no tensor named '" + name + "'");
  return view_tensor(it->second);
}

void Graph::upload(const std::string& name, const std::vector<float>& data) {
  occ::upload(ctx_, named(name), data);
}

std::vector<float> Graph::read(const std::string& name) const {
  return download(ctx_, named(name));
}
std::vector<float> Graph::read(Value v) const {
  return download(ctx_, tensor_of(v));
}
std::vector<float> Graph::read_grad(Value v) const {
  Tensor g = grad_of(v);
  if (!g.defined()) throw std::invalid_argument("graph: value has no gradient");
  return download(ctx_, g);
}

Graph::Param& Graph::parameter_named(const std::string& name) {
  for (auto& p : params_)
    if (p.name == name) return p;
  throw std::invalid_argument("graph: no parameter named '" + name + "'");
}

std::vector<int64_t> Graph::parameter_shape(const std::string& name) const {
  for (const auto& p : params_)
    if (p.name == name) return p.dims;
  throw std::invalid_argument("graph: no parameter named '" + name + "'");
}

std::vector<SegmentTime> Graph::segment_times() const {
  return recorder_ ? recorder_->segment_times() : std::vector<SegmentTime>{};
}

std::vector<DispatchTime> Graph::dispatch_times() const {
  return recorder_ ? recorder_->dispatch_times() : std::vector<DispatchTime>{};
}

}  // namespace occ
