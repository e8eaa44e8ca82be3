#pragma once
// lavapipe (Mesa's CPU Vulkan driver) compiles every compute shader for vectors of
// $LP_NATIVE_VECTOR_WIDTH bits, read once a process when the driver loads: 256 by default,
// even on a CPU with AVX-512. On the AVX-512 hosts measured (docs/BENCH.md) Mesa 22.3's
// lavapipe at 512 bits runs the conv kernels' 16-lane workgroups ~1.3x faster, so occflow asks
// for 512 there unless the environment names a width. Mesa 25.0.7's lavapipe runs the
// training step 1.7x slower at 512 bits than at 256, so the choice is made only where the
// lavapipe the Vulkan loader will find is of Mesa 22 or older: its ICD file declares a Vulkan
// header version (api_version's patch) of at most 230 (Mesa 22.3's: 1.1.230; 25.0.7's:
// 1.4.305). Later lavapipes keep their default until measured. Mesa's on-disk shader cache does not
// tell the widths apart (code built for 256 bits comes back at 512), so a width other than 256 gets
// a cache folder of its own, unless the environment names one. A process that predicts one pair and
// exits keeps 256 bits: its wait is mostly the pipelines' build, which takes ~1.3x as long at 512
// bits, for a run ~0.1 s shorter. So does the demo, whose result the docs quote.
#include <string>

namespace occ {

enum class LavapipeWorkload {
  kSteps,    // many steps or pairs (training, evaluation, videos, benches): 512 bits
  kOnePair,  // one pair and exit (`infer A B`, `render A B`): the driver's default
  // A run whose figures the docs quote (`occflow demo`): the driver's default, the width they
  // were measured at; at 512 bits the 16-lane kernels' other summation order leads its
  // training elsewhere (docs/BENCH.md, "The demo at 512 bits").
  kReference,
};

struct LavapipeWidth {
  int bits = 256;            // the width lavapipe will use (a Vulkan instance not yet made)
  bool chosen = false;       // occflow set it (AVX-512, no $LP_NATIVE_VECTOR_WIDTH)
  std::string shader_cache;  // the $MESA_SHADER_CACHE_DIR occflow set, or empty
  std::string why;           // who decided, in words (`occflow devices` prints it)
};

// The Vulkan header version (api_version's patch) the lavapipe ICD files the loader would
// read declare: the highest, or -1 where none is found. The files: $VK_DRIVER_FILES, else
// $VK_ICD_FILENAMES (files or folders, ':'-separated), else the loader's standard folders.
int lavapipe_icd_header_version();

// Sets $LP_NATIVE_VECTOR_WIDTH and $MESA_SHADER_CACHE_DIR as above, before the process's
// first Vulkan instance (create_instance calls it with kSteps; a one-pair command calls it
// first); the first call decides, later calls return the same. Harmless for other drivers,
// which do not read these variables.
const LavapipeWidth& prepare_lavapipe_width(LavapipeWorkload workload = LavapipeWorkload::kSteps);

}  // namespace occ
