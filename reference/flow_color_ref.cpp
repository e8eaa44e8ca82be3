#include "reference/flow_color_ref.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

namespace occ::ref {
namespace {

// round(atan(2^-i) / pi * 2^30): CORDIC angles in units of pi * 2^-30.
constexpr int32_t kAtan[28] = {
    268435456, 158466703, 83729454, 42502378, 21333666, 10677233, 5339919, 2670123, 1335082, 667543,
    333772,    166886,    83443,    41722,    20861,    10430,    5215,    2608,    1304,    652,
    326,       163,       81,       41,       20,       10,       5,       3};
constexpr uint32_t kInvK15 = 19898;  // round(2^15 / K), K = prod sqrt(1 + 2^-2i), 28 steps
constexpr int32_t kHalfTurn = 1 << 30, kQuarterTurn = 1 << 29;

}  // namespace

const std::array<std::array<int, 3>, kWheelColours>& middlebury_wheel() {
  static const auto wheel = [] {
    std::array<std::array<int, 3>, kWheelColours> w{};
    int k = 0;
    const int RY = 15, YG = 6, GC = 4, CB = 11, BM = 13, MR = 6;
    for (int i = 0; i < RY; ++i) w[k++] = {255, 255 * i / RY, 0};
    for (int i = 0; i < YG; ++i) w[k++] = {255 - 255 * i / YG, 255, 0};
    for (int i = 0; i < GC; ++i) w[k++] = {0, 255, 255 * i / GC};
    for (int i = 0; i < CB; ++i) w[k++] = {0, 255 - 255 * i / CB, 255};
    for (int i = 0; i < BM; ++i) w[k++] = {255 * i / BM, 0, 255};
    for (int i = 0; i < MR; ++i) w[k++] = {255, 0, 255 - 255 * i / MR};
    return w;
  }();
  return wheel;
}

float flow_color_inv_max(float max_flow) {
  return 1.0f / max_flow;  // one IEEE float division, as viz/flow_color.cpp does
}

std::array<uint8_t, 3> flow_color_pixel(float u, float v, bool valid, float inv_max) {
  bool ok =
      valid && !std::isnan(u) && !std::isnan(v) && std::fabs(u) <= 1e9f && std::fabs(v) <= 1e9f;
  if (!ok) return {0, 0, 0};
  volatile float nu_ = u * inv_max, nv_ = v * inv_max;  // one rounding each, as on the GPU
  float nu = nu_, nv = nv_;
  const float tiny = 5.421010862e-20f;  // 2^-64
  if (std::fabs(nu) < tiny) nu = 0.0f;
  if (std::fabs(nv) < tiny) nv = 0.0f;
  float m = std::max(std::fabs(nu), std::fabs(nv));
  bool big = m > 2.0f;
  float scale = 134217728.0f;  // 2^27
  if (big) {
    int32_t e = (std::bit_cast<int32_t>(m) >> 23) - 127;
    scale = std::bit_cast<float>(int32_t((127 + 26 - e) << 23));
  }
  int32_t X = int32_t(-nu * scale), Y = int32_t(-nv * scale);  // exact: power-of-two scale
  int32_t zlo = -kQuarterTurn, zhi = kQuarterTurn, off = 0;
  if (X < 0) {
    X = -X;
    if (Y <= 0) {
      off = -kHalfTurn;
      zlo = 0;
    } else {
      off = kHalfTurn;
      zhi = 0;
    }
    Y = -Y;
  }
  int32_t z = 0;
  for (int k = 0; k < 28; ++k) {
    int32_t dx = Y >> k, dy = X >> k;
    if (Y > 0) {
      X += dx;
      Y -= dy;
      z += kAtan[k];
    } else {
      X -= dx;
      Y += dy;
      z -= kAtan[k];
    }
  }
  int32_t a = off + std::clamp(z, zlo, zhi);
  uint32_t fk = (uint32_t(a + kHalfTurn) >> 6) * 27u;
  uint32_t k0 = fk >> 24, k1 = (k0 + 1u) % 55u, f16 = (fk >> 8) & 0xFFFFu;
  uint32_t r16 = big ? 0xFFFFFFFFu : ((uint32_t(X) >> 12) * kInvK15) >> 14;
  bool dim = r16 > 65536u;
  const auto& w = middlebury_wheel();
  std::array<uint8_t, 3> rgb{};
  for (int b = 0; b < 3; ++b) {
    uint32_t C = uint32_t(w[k0][b]) * (65536u - f16) + uint32_t(w[k1][b]) * f16;
    uint32_t B16 = dim ? (C * 3u) >> 2 : 16711680u - ((r16 * ((16711680u - C) >> 8)) >> 8);
    rgb[b] = uint8_t((B16 + 32768u) >> 16);
  }
  return rgb;
}

std::array<double, 3> flow_color_classic(double u, double v, bool valid, double max_flow) {
  if (!valid || std::isnan(u) || std::isnan(v) || std::fabs(u) > 1e9 || std::fabs(v) > 1e9)
    return {0, 0, 0};
  u /= max_flow;
  v /= max_flow;
  double rad = std::sqrt(u * u + v * v);
  double a = std::atan2(-v, -u) / std::numbers::pi;
  double fk = (a + 1.0) / 2.0 * (kWheelColours - 1);
  int k0 = std::min(int(fk), kWheelColours - 1);
  int k1 = (k0 + 1) % kWheelColours;
  double f = fk - k0;
  const auto& w = middlebury_wheel();
  std::array<double, 3> out{};
  for (int b = 0; b < 3; ++b) {
    double col = ((1 - f) * w[k0][b] + f * w[k1][b]) / 255.0;
    col = rad <= 1 ? 1 - rad * (1 - col) : col * 0.75;
    out[b] = 255.0 * col;
  }
  return out;
}

RefTensor flow_color(const RefTensor& flow, const RefTensor* valid, float max_flow) {
  const Shape& s = flow.s;
  RefTensor out({s.n, 3, s.h, s.w});
  float inv = flow_color_inv_max(max_flow);
  for (int n = 0; n < s.n; ++n)
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x) {
        bool ok = !valid || valid->at(n, 0, y, x) > 0.5;
        auto c = flow_color_pixel(float(flow.at(n, 0, y, x)), float(flow.at(n, 1, y, x)), ok, inv);
        for (int b = 0; b < 3; ++b) out.at(n, b, y, x) = c[b];
      }
  return out;
}

}  // namespace occ::ref
