// Shared by the reduce_*.comp passes: every pass sums REDUCE_K = 16 values per invocation
// as a balanced pairwise tree (depth 4), so a whole reduction is one fixed-order tree:
// deterministic, no atomics, error growing with log2(n), and no loop at all per
// invocation however large the input (lavapipe truncates loops at 65,535 iterations).
#ifndef OCCFLOW_REDUCE_COMMON_GLSL
#define OCCFLOW_REDUCE_COMMON_GLSL

#define REDUCE_K 16u

// out_ = the pairwise tree of f_(j_ + k * s_), k = 0..15: level 1 adds k and k + 8, level 2
// k and k + 4, level 3 k and k + 2, level 4 k and k + 1 (written out: no arrays, no loop).
#define REDUCE_TREE16(f_, j_, s_, out_)                                                    \
  float out_;                                                                              \
  {                                                                                        \
    float a0_ = f_(j_) + f_(j_ + 8u * s_), a4_ = f_(j_ + 4u * s_) + f_(j_ + 12u * s_);     \
    float a2_ = f_(j_ + 2u * s_) + f_(j_ + 10u * s_), a6_ = f_(j_ + 6u * s_) + f_(j_ + 14u * s_); \
    float a1_ = f_(j_ + 1u * s_) + f_(j_ + 9u * s_), a5_ = f_(j_ + 5u * s_) + f_(j_ + 13u * s_); \
    float a3_ = f_(j_ + 3u * s_) + f_(j_ + 11u * s_), a7_ = f_(j_ + 7u * s_) + f_(j_ + 15u * s_); \
    out_ = ((a0_ + a4_) + (a2_ + a6_)) + ((a1_ + a5_) + (a3_ + a7_));                      \
  }

#endif
