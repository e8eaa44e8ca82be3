#pragma once
// A static computation graph: built once for fixed shapes, then compiled (memory planned
// by lifetime, command buffers recorded once, one segment per named stage) and replayed
// every step. Values are views (batch range x channel range) of base allocations, so a
// dense block writes each conv straight into its slice of one concat tensor.
//
// Autodiff: backward(loss) walks the nodes in reverse. Gradient writes follow "first
// writer overwrites, later writers add", tracked per (sample, channel) plane of every
// gradient; a plane no op wrote is zero-filled only where it is read.
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "engine/optim/adam.h"
#include "engine/optim/grad_stats.h"
#include "engine/runtime/buffer.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ {

class Context;
class Arena;

struct Value {
  int id = -1;
  bool valid() const { return id >= 0; }
};

// What an op's recorders see at record time.
class NodeIO {
 public:
  const Tensor& in(size_t i) const { return ins.at(i); }
  const Tensor& out(size_t i) const { return outs.at(i); }
  const Tensor& scratch(size_t i) const { return scratches.at(i); }
  // Backward only. grad_out is always defined (zeros where nothing flowed back).
  const Tensor& grad_out(size_t i) const { return grad_outs.at(i); }
  // Undefined when input i needs no gradient.
  const Tensor& grad_in(size_t i) const { return grad_ins.at(i); }
  bool needs_grad(size_t i) const { return grad_ins.at(i).defined(); }
  // False: overwrite grad_in(i); true: add into it.
  bool accumulate(size_t i) const { return accumulates.at(i); }

  std::vector<Tensor> ins, outs, scratches, grad_outs, grad_ins;
  std::vector<bool> accumulates;
};

using RecordFn = std::function<void(Recorder&, const NodeIO&)>;

struct OpDef {
  std::string name;
  std::vector<Value> inputs, outputs;
  std::vector<Shape> forward_scratch, backward_scratch;
  RecordFn forward;
  RecordFn backward;  // empty: no gradient flows through this op
};

using optim::AdamConfig;

struct MemoryReport {
  uint64_t planned_peak = 0;   // the shared activation/gradient buffer
  uint64_t planned_naive = 0;  // the same blocks without reuse
  uint64_t persistent = 0;     // inputs, kept values
  uint64_t parameters = 0;     // params + grads + Adam moments
  size_t blocks = 0;
};

class Graph {
 public:
  explicit Graph(Context& ctx);
  ~Graph();
  Graph(const Graph&) = delete;
  Graph& operator=(const Graph&) = delete;
  Context& context() { return ctx_; }

  // ---- building
  Value input(const std::string& name, Shape s);
  // `dims`: the parameter's natural shape in checkpoints (e.g. OIHW, or [C] for a bias);
  // default {n, c, h, w}.
  Value parameter(const std::string& name, Shape s, std::vector<int64_t> dims = {});
  std::vector<int64_t> parameter_shape(const std::string& name) const;
  Value tensor(Shape s, const std::string& name = "");  // an activation written by ops
  Value slice_channels(Value v, int c0, int count);
  Value slice_batch(Value v, int n0, int count);
  Value stop_gradient(Value v);  // same data, no gradient flows back through this use
  void keep(Value v, const std::string& name);  // readable after run()
  void segment(const std::string& name);        // nodes added next belong to this segment
  const Shape& shape(Value v) const;
  void add(OpDef op);

  // Adds the backward pass of `loss` (a 1-element value, seeded with d loss = 1).
  void backward(Value loss);
  // Adam (engine/optim/adam.h) after the backward pass of every run().
  void set_optimizer(const AdamConfig& cfg) { adam_config_ = std::make_unique<AdamConfig>(cfg); }

  // Plans memory, allocates, records. After this: upload inputs / params, run().
  void compile();
  bool compiled() const { return recorder_ != nullptr; }

  // ---- running
  // lr for the optimizer step of the next run(); lr = 0 (or no optimizer) skips updates.
  void set_learning_rate(float lr) { lr_ = lr; }
  void run();
  // run() in its three parts, for a caller that works between them (data-parallel
  // training exchanges the loss normalisers after the forward pass and sums the gradients
  // before the update): the forward segments; the backward ones; the gradient statistics
  // and the optimizer. Each part's writes are readable by the host when it returns.
  void run_forward();
  void run_backward();
  void run_update();
  uint64_t adam_step() const { return adam_ ? adam_->step() : adam_t_; }
  void set_adam_step(uint64_t t);

  // ---- access by name (after compile)
  Tensor tensor_of(Value v) const;
  Tensor grad_of(Value v) const;                // undefined if no gradient
  Tensor named(const std::string& name) const;  // inputs, params, kept values
  void upload(const std::string& name, const std::vector<float>& data);
  std::vector<float> read(const std::string& name) const;
  std::vector<float> read(Value v) const;
  std::vector<float> read_grad(Value v) const;

  struct Param {
    std::string name;
    Value value;
    Tensor data, grad, m, v;
    std::vector<int64_t> dims;
  };
  const std::vector<Param>& parameters() const { return params_; }
  Param& parameter_named(const std::string& name);
  // Whole parameter buffers (one dispatch over all of them).
  Tensor all_params() const;
  Tensor all_grads() const;

  std::vector<SegmentTime> segment_times() const;
  // Per-dispatch times of the last run (OCCFLOW_PROFILE_DISPATCHES=1 at compile(); else empty).
  std::vector<DispatchTime> dispatch_times() const;
  MemoryReport memory_report() const { return report_; }
  // Flags from the last run: 1 if the gradients (and loss) were all finite.
  bool last_step_finite() const;
  double last_grad_norm() const;

 private:
  struct ValueInfo {
    int base;
    int n0, c0;
    Shape shape;
    bool no_grad = false;
  };
  enum class Kind { Input, Parameter, Activation, Gradient, ParamGrad };
  struct BaseInfo {
    Shape shape;
    Kind kind;
    std::string name;
    bool requires_grad = false;
    bool keep = false;
    int grad = -1;                 // gradient base
    std::vector<uint8_t> written;  // per (n, c) plane, gradients only, while building backward
    int first = 1 << 30, last = -1;
    Tensor tensor;
  };
  struct Node {
    OpDef op;
    std::string segment;
    bool has_grad_path = false;
  };
  // One step of the schedule.
  struct Step {
    enum Type { Forward, Backward, Fill } type;
    int node = -1;
    std::string segment;
    // Backward: per input, its gradient value (-1: none) and accumulate flag.
    std::vector<int> grad_in;
    std::vector<bool> accumulate;
    std::vector<int> grad_out;
    // Fill: a gradient value region and the value.
    int fill_value = -1;
    float fill = 0;
  };

  int new_value(int base, int n0, int c0, Shape s, bool no_grad = false);
  int new_base(Shape s, Kind k, const std::string& name);
  int grad_value(int value);  // gradient view matching `value` (creates the base)
  // Marks the value's planes written; appends zero-fills for unwritten ones when partial.
  // Returns whether the op must accumulate.
  bool claim_grad(int grad_value_id, const std::string& segment);
  bool grad_written(int grad_value_id, bool* partial) const;
  // Zero-fills the planes of a gradient view that no op wrote yet.
  void ensure_grad_defined(int grad_value_id, const std::string& segment);
  Tensor view_tensor(int value) const;
  void touch(int value, int step);
  // compile()'s parts, in order.
  void plan_lifetimes(const std::vector<std::vector<int>>& fwd_scratch,
                      const std::vector<std::vector<int>>& bwd_scratch);
  void allocate_parameters(uint64_t align);
  void allocate_activations(uint64_t align);
  void record(const std::vector<std::vector<int>>& fwd_scratch,
              const std::vector<std::vector<int>>& bwd_scratch);

  Context& ctx_;
  std::vector<ValueInfo> values_;
  std::vector<BaseInfo> bases_;
  std::vector<Node> nodes_;
  std::vector<Step> steps_;
  std::map<std::string, int> names_;  // name -> value
  std::vector<Param> params_;
  std::string segment_ = "main";
  bool has_backward_ = false;
  std::unique_ptr<AdamConfig> adam_config_;
  float lr_ = 0;
  uint64_t adam_t_ = 0;  // the step set before compile() made the optimizer

  std::unique_ptr<Buffer> planned_, param_buf_, grad_buf_;
  std::unique_ptr<Arena> persistent_;
  std::unique_ptr<Recorder> recorder_;
  size_t backward_begin_ = 0, update_begin_ = 0;  // segment indices of the phases
  std::unique_ptr<optim::Adam> adam_;
  std::unique_ptr<optim::GradStats> grad_stats_;
  uint64_t param_floats_ = 0;
  MemoryReport report_;
};

}  // namespace occ
