#pragma once
// What the parts of conv2d share (not for use outside engine/ops/conv2d/): the checks,
// the packed kernels' plans (plan.cpp), the packing and the packed conv (packed.cpp) and
// the plain kernels (naive.cpp). The API is engine/ops/conv2d.h.
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <vector>

#include "engine/ops/conv2d.h"

namespace occ::ops::conv2d_detail {

constexpr uint32_t kChunkPx = 4096;  // pixels per plain grad-weight partial sum (< 60,000 loops)
// Scratch floats beyond the packed operands: room to align their two regions.
constexpr size_t kSlack = 2 * 256 / 4;

// ---- checks and shapes (plan.cpp)
void check_params(const char* op, const Conv2dParams& p);
void check_weights(const char* op, const Tensor& w, const Tensor& b, int cin, int cout,
                   const Conv2dParams& p);
Shape out_shape(const Shape& x, int cout, const Conv2dParams& p);
// A stride-1 conv whose off-centre taps all read padding (dilation >= both input sides) is
// exactly a 1x1 conv of the centre weights; effective() is that 1x1 geometry, or p.
bool reduces_to_1x1(const Shape& x, const Conv2dParams& p);
Conv2dParams effective(const Shape& x, const Conv2dParams& p);
// Nominal flops of one pass (forward, grad-input or grad-weight alike).
double pass_flops(const Shape& x, int cout, const Conv2dParams& p0);
uint32_t n_chunks(const Shape& y);  // the plain grad-weight's partial sums
inline size_t align4(size_t v) {
  return (v + 3) / 4 * 4;
}

// ---- the packed kernels' geometry (plan.cpp)
// Geometry of one packed conv (conv2d_conv.comp): a stride-`stride` conv of a `cin`-channel
// input (its source `up`-upsampled, zero-padded by `pad`) to `cout` channels of ho x wo.
struct Packed {
  int k, stride, dil, pad, up, P, M, R;
  int src_k;  // the weights' kernel size: k, or > k when only the centre tap is packed
  int n, cin, src_h, src_w, cout, ho, wo;
  uint32_t ncb, nob, hp, wp, gx, nby;  // nby: row blocks (of R rows) an image
  uint32_t n_inv;  // column blocks (invocations) a row; gx = n_inv / lanes rounded up
  // Channel blocks packed at a time: ncb, or fewer when one sample's packed input would
  // pass the tuning's max_packed_bytes (the partial sums of the chunks accumulate in the output).
  uint32_t cbc;
  size_t weight_floats() const { return size_t(nob) * ncb * k * k * M * 8 * 8; }
  size_t input_floats() const { return size_t(n) * cbc * hp * wp * 8; }
  size_t floats() const { return weight_floats() + input_floats(); }
};

// The packed conv of a `cin`-channel input (its source `up`-upsampled) to `cout` channels.
Packed plan(int k, int stride, int dil, int up, int n, int cin, int src_h, int src_w, int cout,
            int ho, int wo, int P, int M, int R = 1, bool lane_rows = false, int lanes = 8);

struct GridXY {
  uint32_t x, y;
};
// n workgroups as x * y >= n with x <= t.max_grid_x (the surplus ones return at once).
GridXY grid_xy(uint32_t n, const Conv2dTuning& t);

// Samples a slice such that its packed operands (per_sample floats each) stay under budget.
int slice_n(int n, size_t per_sample_floats, uint64_t budget);
// One sample at a time in chunks of channel blocks when a sample's packed input passes
// `budget` bytes. Returns whether it chunked.
bool chunk_channel_blocks(Packed& g, uint64_t budget);
// g1 planned for one sample, sliced over n samples within t.max_packed_bytes.
Packed sliced(const Packed& g1, int n, const Conv2dTuning& t);

// Plans for one slice of the batch: the forward, the grad-input (a stride-1 conv of dy
// upsampled by the stride, transposed weights) and a mirror (the whole batch).
Packed forward_plan(const Shape& x, int cout, const Conv2dParams& p0, const Conv2dTuning& t);
Packed grad_input_plan(const Shape& x, int cout, const Conv2dParams& p0, const Conv2dTuning& t);
Packed mirror_plan(const Shape& x, int cout, const Conv2dParams& p, const Conv2dTuning& t);
void check_mirror(const char* op, const Tensor& mirror, const Packed& g);

void check_grad_input(const char* op, const Tensor& dy, const Tensor& y, const Tensor& w,
                      const Tensor& dx, const Conv2dParams& p);  // (conv2d.cpp)

// ---- packing and the packed conv (packed.cpp)
// conv2d_pack_input.comp: src (times LReLU'(yact) when yact is given) into dst, which
// holds p_sncb channel blocks a sample (0: ncb).
void pack_input(Recorder& rec, const Tensor& src, const Tensor& yact, const Tensor& dst, int n,
                int c, int h, int w, uint32_t ncb, uint32_t hp, uint32_t wp, int pad, int up,
                const Conv2dTuning& t, uint32_t p_sncb = 0);
// 32-byte aligned regions of the given float counts out of a scratch tensor.
std::vector<Tensor> carve(Context& ctx, const char* op, const Tensor& scratch,
                          std::initializer_list<size_t> floats);
// The channel blocks a sample of a packed view holds.
uint32_t sample_blocks(const Tensor& packed);
// Packs w (transposed or not) and src (times LReLU'(yact)), runs the conv over the batch
// in slices of g.n samples; with `prepacked`, src is already packed in g's layout.
void run_packed(Recorder& rec, const char* op, const Packed& g, const Tensor& src,
                const Tensor& yact, const Tensor& w, bool transpose, const Tensor& bias,
                const Tensor& dst, bool lrelu, bool accumulate, const Tensor& scratch,
                const Conv2dTuning& t, const Tensor& prepacked = {});

// ---- the plain kernels (naive.cpp): any device, no scratch beyond grad-weight's partials
void naive_forward(Recorder& rec, const Tensor& x, const Tensor& w, const Tensor& b,
                   const Tensor& y, const Conv2dParams& p);
void naive_grad_input(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& w,
                      const Tensor& dx, const Conv2dParams& p, bool accumulate);
void naive_grad_weight(Recorder& rec, const Tensor& dy, const Tensor& y, const Tensor& x,
                       const Tensor& dw, const Tensor& db, const Conv2dParams& p, bool accumulate,
                       const Tensor& scratch);
// conv2d_reduce_partials.comp: dw, db (+)= the fixed-order sum of the chunks' partials;
// taps > 1: the partials hold only the centre tap of each k x k kernel.
void reduce_partials(Recorder& rec, const Tensor& part, const Tensor& dw, const Tensor& db,
                     uint32_t nw, uint32_t ne, uint32_t nc, bool accumulate, uint32_t taps = 1);

}  // namespace occ::ops::conv2d_detail
