#pragma once
// The boundary dilated warp of SPEC §4 as a graph op: the second frame is sampled from its
// raw window (the crop plus what lies around it), so a flow that leaves the crop still
// finds pixels, and a validity mask marks the positions that leave the raw frame. Over the
// engine's windowed warp (engine/ops/warp.h: warp_window_forward / _backward).
#include "engine/graph/graph.h"

namespace occ::loss {

struct BdwResult {
  Value warped, valid;
};

// warped = S(raw, p0 + p + flow(p)), valid = 1 where that position lies inside the raw
// frame. raw: N x C x Hr x Wr, flow: N x 2 x H x W, p0: the crops' offsets (x, y) per
// sample, 2N floats. Gradient to flow only (raw and p0 are data).
BdwResult bdw(Graph& g, Value raw, Value flow, Value p0);

}  // namespace occ::loss
