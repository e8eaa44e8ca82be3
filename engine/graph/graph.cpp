#include "engine/graph/graph.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include "engine/graph/memory_plan.h"
#include "engine/ops/elementwise.h"
#include "engine/ops/op_util.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/context.h"
#include "engine/runtime/error.h"
#include "engine/runtime/transfer.h"

namespace occ {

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
  plan_lifetimes(fwd_scratch, bwd_scratch);
  const uint64_t align = std::max<uint64_t>(256, ctx_.limits().minStorageBufferOffsetAlignment);
  allocate_parameters(align);
  allocate_activations(align);
  record(fwd_scratch, bwd_scratch);
}

// First and last schedule step of every value's base.
void Graph::plan_lifetimes(const std::vector<std::vector<int>>& fwd_scratch,
                           const std::vector<std::vector<int>>& bwd_scratch) {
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
}

// Parameters: one buffer each for data and gradients (and Adam's two moments), one layout.
void Graph::allocate_parameters(uint64_t align) {
  uint64_t off = 0;
  std::vector<uint64_t> param_off;
  for (auto& p : params_) {
    param_off.push_back(off);
    uint64_t bytes = 4 * uint64_t(shape(p.value).numel());
    off += (bytes + align - 1) / align * align;
  }
  param_floats_ = std::max<uint64_t>(off / 4, 1);
  report_.parameters = 4 * param_floats_ * (adam_config_ ? 4 : 2);
  if (!params_.empty()) {
    param_buf_ =
        std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "parameters");
    grad_buf_ = std::make_unique<Buffer>(ctx_, 4 * param_floats_, MemoryKind::Device, "gradients");
    zero_buffer(ctx_, *param_buf_);
    zero_buffer(ctx_, *grad_buf_);
    if (adam_config_) {
      adam_ = std::make_unique<optim::Adam>(ctx_, *adam_config_, param_floats_);
      adam_->set_step(adam_t_);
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
      p.m = adam_->m(param_off[i], s);
      p.v = adam_->v(param_off[i], s);
    }
  }
}

// Inputs and kept values persist; everything else shares one buffer, planned by lifetime.
void Graph::allocate_activations(uint64_t align) {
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
  grad_stats_ = std::make_unique<optim::GradStats>(*persistent_, param_floats_);
}

// One command buffer segment per named stage, then the optimizer's.
void Graph::record(const std::vector<std::vector<int>>& fwd_scratch,
                   const std::vector<std::vector<int>>& bwd_scratch) {
  recorder_ = std::make_unique<Recorder>(ctx_);
  Recorder& rec = *recorder_;
  std::string current;
  // The phases of run_forward / run_backward / run_update: each ends with the host able to
  // read what it wrote; set to the phase's first segment when it begins.
  backward_begin_ = update_begin_ = SIZE_MAX;
  for (const Step& st : steps_) {
    if (st.segment != current) {
      const bool first_backward =
          backward_begin_ == SIZE_MAX && st.segment.rfind("backward ", 0) == 0;
      if (first_backward && !current.empty()) rec.host_barrier();
      rec.segment(st.segment);
      if (first_backward) backward_begin_ = rec.segment_count() - 1;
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
  if (has_backward_ && param_buf_) {
    if (!current.empty()) rec.host_barrier();
    rec.segment("optimizer");
    update_begin_ = rec.segment_count() - 1;
    grad_stats_->record(rec, all_grads());
    if (adam_) adam_->record(rec, all_params(), all_grads(), grad_stats_->stats());
  }
  rec.finish();
  // A phase that recorded nothing is empty: it begins where the next one does.
  update_begin_ = std::min(update_begin_, rec.segment_count());
  backward_begin_ = std::min(backward_begin_, update_begin_);
}

Tensor Graph::all_params() const {
  return param_buf_ ? Tensor(param_buf_.get(), 0, Shape{1, 1, 1, int(param_floats_)}) : Tensor();
}
Tensor Graph::all_grads() const {
  return grad_buf_ ? Tensor(grad_buf_.get(), 0, Shape{1, 1, 1, int(param_floats_)}) : Tensor();
}

void Graph::set_adam_step(uint64_t t) {
  adam_t_ = t;
  if (adam_) adam_->set_step(t);
}

void Graph::run() {
  if (!recorder_) throw std::logic_error("graph: run() before compile()");
  // The recorded Adam dispatch reads this step's hyperparameters from its control block.
  if (adam_) adam_->begin_step(lr_);
  recorder_->run();
  if (adam_ && lr_ > 0) adam_->end_step(last_step_finite());
}

void Graph::run_forward() {
  if (!recorder_) throw std::logic_error("graph: run_forward() before compile()");
  recorder_->run(0, backward_begin_);
}

void Graph::run_backward() {
  if (!recorder_) throw std::logic_error("graph: run_backward() before compile()");
  recorder_->run(backward_begin_, update_begin_);
}

void Graph::run_update() {
  if (!recorder_) throw std::logic_error("graph: run_update() before compile()");
  if (adam_) adam_->begin_step(lr_);
  recorder_->run(update_begin_, recorder_->segment_count());
  if (adam_ && lr_ > 0) adam_->end_step(last_step_finite());
}

bool Graph::last_step_finite() const {
  if (!grad_stats_ || !has_backward_ || !param_buf_) return true;
  return grad_stats_->finite(ctx_);
}

double Graph::last_grad_norm() const {
  if (!grad_stats_ || !has_backward_ || !param_buf_) return 0;
  return grad_stats_->norm(ctx_);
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
