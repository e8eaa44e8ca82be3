#pragma once
// Graph-building functions: each adds one op (forward + backward recorders) to a Graph,
// so a network reads like its math: y = nn::conv2d(g, x, w, b, {3, 1, 1, true}).
#include <string>

#include "engine/graph.h"

namespace occ::nn {

// y = alpha * a + beta * b (b the same shape as a).
Value axpby(Graph& g, Value a, float alpha, Value b, float beta, const std::string& name = "axpby");
inline Value add(Graph& g, Value a, Value b) {
  return axpby(g, a, 1.0f, b, 1.0f, "add");
}
inline Value sub(Graph& g, Value a, Value b) {
  return axpby(g, a, 1.0f, b, -1.0f, "sub");
}
Value scale(Graph& g, Value a, float alpha);
// y = a * b, b the same shape or 1 channel broadcast over a's channels (a mask; the
// broadcast operand takes no gradient).
Value multiply(Graph& g, Value a, Value b);
// Writes a into the view `dst` (e.g. a channel slice of a concat tensor).
void copy_into(Graph& g, Value a, Value dst);

}  // namespace occ::nn
