// Bilinear sample positions for the backward warp (SPEC §1) and the boundary dilated warp
// (SPEC §4), and the exact fixed-point accumulation used by the deterministic scatter of
// the warp's gradient by X.
#ifndef OCCFLOW_WARP_COMMON_GLSL
#define OCCFLOW_WARP_COMMON_GLSL

// Flows are clamped to +-2^22 px before splitting, so int conversions stay defined; any
// position that far out samples only zero padding, so nothing observable changes.
const float WARP_FLOW_LIMIT = 4194304.0;

// One axis of q = off + p + u, split exactly into i0 = floor(q) and fraction f = q - i0 in
// [0, 1) without ever forming the rounded sum off + p + u: integer and fractional parts
// are taken separately (both exact in float). With off integral (a crop offset, or 0 for
// the plain warp) f = u - floor(u) exactly, so positions landing on integers (zero or
// integer flow) give f == 0 and the forward-difference derivative convention holds.
void warp_split(float off, int p, float u, out int i0, out float f) {
  u = clamp(u, -WARP_FLOW_LIMIT, WARP_FLOW_LIMIT);
  const float fo = floor(off), fu = floor(u);
  const float t = (off - fo) + (u - fu);  // in [0, 2); exact when off is integral
  const float ft = floor(t);
  i0 = p + int(fo) + int(fu) + int(ft);
  f = t - ft;
}

// --- exact 64-bit fixed-point accumulation with 32-bit atomics -------------------------
// The gradient by X is a scatter (each output pixel adds g * w into 4 arbitrary X pixels).
// Float atomics would make the sum order-dependent; instead each contribution is rounded
// to a 64-bit two's-complement integer k = round(g * w * 2^e) and added with two 32-bit
// atomicAdds (low word, then high word plus the low word's carry). Integer addition is
// exact and commutative, and the carry of each add is counted exactly once, so the final
// 64-bit words are the exact sum mod 2^64 whatever the order: bit-identical every run.
// The scale 2^e is per (n, c) plane, chosen from the plane's max |g| so the sum cannot
// overflow (see warp_fixed_exponent).

// e such that HW * max|g| * 2^e < 2^62 for max|g| = m: with m < 2^(E+1) (E the unbiased
// exponent of m) and HW <= 2^log2_hw, e = 61 - log2_hw - E. Each X pixel receives at most
// one contribution per output pixel of its plane, each |g * w| <= m, so |sum| * 2^e < 2^62.
// For finite m, e lies in [-90, 188]; scaling goes through warp_scale (two ldexp steps, so
// 2^e itself never has to be a float).
int warp_fixed_exponent(uint max_abs_bits, int log2_hw) {
  const int E = int((max_abs_bits >> 23) & 0xffu) - 127;
  return clamp(61 - log2_hw - E, -200, 200);
}
float warp_scale(float v, int e) {
  const int h = e / 2;
  return ldexp(ldexp(v, h), e - h);
}

// v is an already scaled value with |v| < 2^62. Adds round(v) into the 64-bit accumulator
// stored as (lo, hi) words at ACC[i], ACC[i + 1].
#define WARP_FIXED_ADD(ACC, i, v_)                                                \
  {                                                                              \
    const float a_ = roundEven(abs(v_));                                         \
    const uint hi_ = uint(floor(a_ * (1.0 / 4294967296.0)));                     \
    const uint lo_ = uint(a_ - float(hi_) * 4294967296.0);                       \
    uint l_ = lo_, h_ = hi_;                                                     \
    if ((v_) < 0.0) { /* two's complement negate */                              \
      l_ = ~lo_ + 1u;                                                            \
      h_ = ~hi_ + (lo_ == 0u ? 1u : 0u);                                         \
    }                                                                            \
    if (l_ != 0u || h_ != 0u) {                                                  \
      const uint old_ = atomicAdd(ACC[i], l_);                                   \
      uint carry_;                                                               \
      uaddCarry(old_, l_, carry_);                                               \
      atomicAdd(ACC[(i) + 1u], h_ + carry_);                                     \
    }                                                                            \
  }

// The accumulator (lo, hi) as a float (before undoing the scale).
float warp_fixed_to_float(uint lo, uint hi) {
  const bool neg = (hi & 0x80000000u) != 0u;
  if (neg) {
    hi = ~hi + (lo == 0u ? 1u : 0u);
    lo = ~lo + 1u;
  }
  const float v = float(hi) * 4294967296.0 + float(lo);
  return neg ? -v : v;
}

#endif
