// Shared by the reduce_*.comp passes: every pass sums REDUCE_K values per invocation as a
// balanced pairwise tree (depth log2(REDUCE_K)), so a whole reduction is one fixed-order
// tree: deterministic, no atomics, error growing with log2(n), and REDUCE_K loop
// iterations per invocation however large the input.
#ifndef OCCFLOW_REDUCE_COMMON_GLSL
#define OCCFLOW_REDUCE_COMMON_GLSL

#define REDUCE_K 16u

// v[0] = ((v0 + v8) + (v4 + v12)) + ... : a pairwise tree over the REDUCE_K slots.
#define REDUCE_TREE(v)                                        \
  for (uint s_ = REDUCE_K / 2u; s_ > 0u; s_ >>= 1u)           \
    for (uint i_ = 0u; i_ < s_; ++i_) v[i_] = v[i_] + v[i_ + s_];

#endif
