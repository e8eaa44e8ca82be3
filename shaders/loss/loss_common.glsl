// Shared helpers of the fused loss kernels (shaders/loss_*.comp, docs/LOSSES.md).
// Batch convention: 2N samples, the first N are the forward direction, the last N the
// backward one; every normalised term is reduced per direction.
#ifndef OCCFLOW_LOSS_COMMON_GLSL
#define OCCFLOW_LOSS_COMMON_GLSL

// Robust penalty psi(x) = (|x| + 0.01)^0.4 and its derivative; d|x|/dx = 0 at x = 0 (SPEC §1).
float loss_psi(float x) { return pow(abs(x) + 0.01, 0.4); }
float loss_psi_grad(float x) { return sign(x) * 0.4 * pow(abs(x) + 0.01, -0.6); }

// Weight flags (bit field shared by the psi and census kernels).
#define LOSS_HAS_WA 1u
#define LOSS_HAS_WB 2u
#define LOSS_COMPLEMENT_WA 4u

// Per-workgroup partial sums: every kernel that reduces uses 64 invocations and a fixed
// tree order, so the sums are bit-identical run to run.
#define LOSS_LOCAL 64u

#endif
