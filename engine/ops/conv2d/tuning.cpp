#include "engine/ops/conv2d/tuning.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <stdexcept>

#include "engine/runtime/context.h"

namespace occ::ops {
namespace {

// The subgroup size of the device's compute shaders when it runs conv2d_conv.comp (a
// workgroup of 8 or 16 lanes must be one subgroup with shuffles, and 64-bit integers must
// be enabled: u64vec4 loads), else 0.
uint32_t packed_subgroup_size(Context& ctx) {
  VkPhysicalDeviceSubgroupProperties sg{};
  sg.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES;
  VkPhysicalDeviceProperties2 pr{};
  pr.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  pr.pNext = &sg;
  vkGetPhysicalDeviceProperties2(ctx.physical(), &pr);
  const bool ok = ctx.shader_int64() && sg.subgroupSize >= 8 &&
                  (sg.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) &&
                  (sg.supportedOperations & VK_SUBGROUP_FEATURE_SHUFFLE_BIT);
  return ok ? sg.subgroupSize : 0;
}

uint64_t parse_number(std::string_view key, std::string_view v, uint64_t lo, uint64_t hi) {
  uint64_t x = 0;
  auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || end != v.data() + v.size() || x < lo || x > hi)
    throw std::invalid_argument(
        fmt::format("conv2d tuning: {}={} is not a whole number in [{}, {}]", key, v, lo, hi));
  return x;
}

// base's knobs with the device's limits, then $OCCFLOW_CONV_TUNING's overrides.
Conv2dTuning on_device(Context& ctx, Conv2dTuning t) {
  const uint32_t subgroup = packed_subgroup_size(ctx);
  const bool supported = subgroup != 0;
  t.packed = t.packed && supported;
  // 16 lanes where a subgroup is exactly 16 wide (lavapipe at 512 bits); 8 elsewhere, as the
  // kernels were first measured (a GPU's 32- or 64-wide subgroups run a workgroup of 8 too).
  t.lanes = subgroup == 16 ? 16 : 8;
  // The packed operands are read as RGBA32F texels: slices and channel chunks that fit the
  // device's texel limit keep the texel path (a device at the Vulkan minimum of 65,536
  // texels takes 1 MiB a dispatch) rather than the slower storage-buffer variants.
  t.max_packed_bytes =
      std::min<uint64_t>(t.max_packed_bytes, 16ull * ctx.limits().maxTexelBufferElements);
  if (const char* e = std::getenv("OCCFLOW_CONV_TUNING"); e && *e) t.apply(e);
  t.packed = t.packed && supported;  // an override cannot enable kernels the device lacks
  if (!t.packed) t.lanes = 8;        // (the plain kernels have no lanes to widen)
  if (t.packed && uint32_t(t.lanes) > subgroup)
    throw std::invalid_argument(fmt::format(
        "conv2d tuning: lanes={} is wider than the device's subgroups ({})", t.lanes, subgroup));
  return t;
}

// A predicting context's knobs: fewer conv pipelines to build.
Conv2dTuning inference_knobs() {
  Conv2dTuning t;
  t.rows4 = t.partial_blocks = t.fit_rows = false;
  return t;
}

}  // namespace

Conv2dTuning Conv2dTuning::for_device(Context& ctx) {
  return on_device(ctx, Conv2dTuning{});
}

Conv2dTuning Conv2dTuning::for_inference(Context& ctx) {
  return on_device(ctx, inference_knobs());
}

Conv2dTuning Conv2dTuning::for_one_pair(Context& ctx) {
  Conv2dTuning t = inference_knobs();
  t.dil_shared_rate1 = true;
  return on_device(ctx, t);
}

void Conv2dTuning::apply(std::string_view overrides) {
  while (!overrides.empty()) {
    const size_t comma = overrides.find(',');
    const std::string_view item = overrides.substr(0, comma);
    overrides = comma == std::string_view::npos ? std::string_view() : overrides.substr(comma + 1);
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      throw std::invalid_argument(fmt::format("conv2d tuning: '{}' is not key=value", item));
    const std::string_view key = item.substr(0, eq), v = item.substr(eq + 1);
    auto flag = [&] { return parse_number(key, v, 0, 1) != 0; };
    auto small = [&](int lo, int hi) { return int(parse_number(key, v, lo, hi)); };
    if (key == "naive")
      packed = !flag();
    else if (key == "packed")
      packed = flag();
    else if (key == "mirrors")
      mirrors = flag();
    else if (key == "share_packed_weights")
      share_packed_weights = flag();
    else if (key == "pack_vec4")
      pack_vec4 = flag();
    else if (key == "pack_flat")
      pack_flat = flag();
    else if (key == "conv_vec4_store")
      conv_vec4_store = flag();
    else if (key == "dil_shared")
      dil_shared = flag();
    else if (key == "dil_shared_rate1")
      dil_shared_rate1 = flag();
    else if (key == "rows4")
      rows4 = flag();
    else if (key == "partial_blocks")
      partial_blocks = flag();
    else if (key == "fit_rows")
      fit_rows = flag();
    else if (key == "gw_all_rows")
      gw_all_rows = flag();
    else if (key == "gw_stacked")
      gw_stacked = flag();
    else if (key == "gw_pieces")
      gw_pieces = small(1, 4);
    else if (key == "gw_p")
      gw_p = small(1, 4);
    else if (key == "gw_blocks")
      gw_blocks = small(0, 2);
    else if (key == "lanes") {
      lanes = small(8, 16);
      if (lanes != 8 && lanes != 16)
        throw std::invalid_argument(fmt::format("conv2d tuning: lanes={} is not 8 or 16", v));
    } else if (key == "tile_p")
      tile_p = small(0, 4);
    else if (key == "tile_r")
      tile_r = small(0, 4);
    else if (key == "tile_m")
      tile_m = small(0, 2);
    else if (key == "max_packed_bytes")
      max_packed_bytes = parse_number(key, v, 4, 1ull << 40);
    else if (key == "max_grid_x")
      max_grid_x = uint32_t(parse_number(key, v, 1, 65535));
    else
      throw std::invalid_argument(fmt::format("conv2d tuning: unknown key '{}'", key));
  }
}

std::string Conv2dTuning::str() const {
  return fmt::format(
      "packed={},mirrors={},share_packed_weights={},pack_vec4={},pack_flat={},"
      "conv_vec4_store={},dil_shared={},dil_shared_rate1={},rows4={},partial_blocks={},"
      "fit_rows={},gw_all_rows={},gw_stacked={},gw_pieces={},gw_p={},gw_blocks={},lanes={},"
      "tile_p={},tile_r={},tile_m={},max_packed_bytes={},max_grid_x={}",
      int(packed), int(mirrors), int(share_packed_weights), int(pack_vec4), int(pack_flat),
      int(conv_vec4_store), int(dil_shared), int(dil_shared_rate1), int(rows4), int(partial_blocks),
      int(fit_rows), int(gw_all_rows), int(gw_stacked), gw_pieces, gw_p, gw_blocks, lanes, tile_p,
      tile_r, tile_m, max_packed_bytes, max_grid_x);
}

const Conv2dTuning& conv2d_tuning(Context& ctx) {
  return ctx.op_settings<Conv2dTuning>();
}

}  // namespace occ::ops
