// The element an invocation of moments_norm_forward / _backward takes (of both maps).
// FLAT (small planes, hw < 256): gl_GlobalInvocationID.x (+ .z folded, engine/ops/grid.h) is
// the element's index in a map's n * c * hw (< 2^24). Otherwise a 2-D grid: .x the pixel,
// .y the plane n * c + ch (a flat range would pass maxComputeWorkGroupCount on a large map).
// Needs pc.c, pc.hw, pc.total, pc.inv_hw, pc.inv_c.
#ifndef OCCFLOW_MOMENTS_NORM_INDEX_GLSL
#define OCCFLOW_MOMENTS_NORM_INDEX_GLSL
bool element(out uint n, out uint ch, out uint p) {
  if (FLAT) {
    const uint e = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
    if (e >= pc.total) return false;
    const uint plane = div_small(e, pc.hw, pc.inv_hw);
    p = e - plane * pc.hw;
    n = div_small(plane, pc.c, pc.inv_c);
    ch = plane - n * pc.c;
    return true;
  }
  p = gl_GlobalInvocationID.x;
  if (p >= pc.hw) return false;
  n = div_small(gl_GlobalInvocationID.y, pc.c, pc.inv_c);
  ch = gl_GlobalInvocationID.y - n * pc.c;
  return true;
}
#endif
