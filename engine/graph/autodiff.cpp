// Graph's autodiff: backward(loss) and the bookkeeping of gradient writes ("first writer
// overwrites, later writers add", per (sample, channel) plane; graph.h).
#include <fmt/format.h>

#include <stdexcept>

#include "engine/graph/graph.h"

namespace occ {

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

}  // namespace occ
