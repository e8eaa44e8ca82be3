// The element an invocation of moments_norm_forward / _backward takes, and its map t.
// FLAT (small planes, hw < 256): gl_GlobalInvocationID.x (+ .z folded, engine/ops/grid.h) is
// the element's index in the map's n * c * hw (< 2^24), .y the map. Otherwise a 2-D grid:
// .x the pixel, .y the plane n * c + ch, .z the map (a flat range would pass
// maxComputeWorkGroupCount on a large map). Needs pc.c, pc.hw, pc.total, pc.inv_hw, pc.inv_c.
#ifndef OCCFLOW_MOMENTS_NORM_INDEX_GLSL
#define OCCFLOW_MOMENTS_NORM_INDEX_GLSL
bool element(out uint n, out uint ch, out uint p, out uint t) {
  if (FLAT) {
    const uint e = gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * 256u;
    t = gl_GlobalInvocationID.y;
    if (e >= pc.total) return false;
    const uint plane = div_small(e, pc.hw, pc.inv_hw);
    p = e - plane * pc.hw;
    n = div_small(plane, pc.c, pc.inv_c);
    ch = plane - n * pc.c;
    return true;
  }
  p = gl_GlobalInvocationID.x;
  t = gl_GlobalInvocationID.z;
  if (p >= pc.hw) return false;
  n = gl_GlobalInvocationID.y / pc.c;
  ch = gl_GlobalInvocationID.y - n * pc.c;
  return true;
}
#endif
