// One axis of a bilinear resize with half-pixel centres (F.interpolate(mode='bilinear',
// align_corners=False)), shared by resize_forward.comp and resize_backward.comp so both
// compute bit-identical positions and weights.
#ifndef OCCFLOW_RESIZE_AXIS_GLSL
#define OCCFLOW_RESIZE_AXIS_GLSL

// Output index o reads the source position s = max(0, (o + 0.5) * ratio - 0.5) (ratio =
// input pixels per output pixel); i0 = floor(s), i1 = i0 + 1, both clamped to the last
// input index, and the weight of i1 is s - floor(s) (PyTorch's h1lambda).
struct ResizeTap {
  uint i0, i1;
  float l1;
};
ResizeTap resize_tap(uint o, float ratio, uint in_size) {
  float s = max(0.0, (float(o) + 0.5) * ratio - 0.5);
  uint f = uint(s);
  ResizeTap t;
  t.i0 = min(f, in_size - 1u);
  t.i1 = min(t.i0 + 1u, in_size - 1u);
  t.l1 = s - float(f);
  return t;
}
// Weight of input index i in output index o's blend (0 when o does not read i).
float resize_weight(uint o, uint i, float ratio, uint in_size) {
  ResizeTap t = resize_tap(o, ratio, in_size);
  return (t.i0 == i ? 1.0 - t.l1 : 0.0) + (t.i1 == i ? t.l1 : 0.0);
}

#endif
