#include "net/tiles.h"

#include <algorithm>
#include <stdexcept>

namespace occ::net {
namespace {

int padded(int n) {
  return (n + 63) / 64 * 64;
}

// k tiles of length t over len, evenly spread, first at 0 and last at len - t.
std::vector<int> origins(int len, int t, int k) {
  std::vector<int> o(size_t(k), 0);
  for (int i = 1; i < k; ++i) o[size_t(i)] = int((long long)(len - t) * i / (k - 1));
  return o;
}

// The tile length that covers len with k tiles overlapping by `overlap`, rounded up to a
// multiple of 64 (no padding waste inside a tile), and no longer than len.
int tile_length(int len, int k, int overlap) {
  if (k == 1) return len;
  const int need = (len + (k - 1) * overlap + k - 1) / k;
  return std::min(len, padded(need));
}

}  // namespace

TilePlan plan_tiles(int w, int h, const TileOptions& opts) {
  if (w < 1 || h < 1) throw std::invalid_argument("plan_tiles: empty frame");
  if (opts.max_pixels < 64 * 64 || opts.overlap < 0)
    throw std::invalid_argument("plan_tiles: max_pixels must be >= 4096 and overlap >= 0");
  TilePlan best;
  long long best_tiles = -1;
  // Few tiles first; among equal counts, the squarer tiles (more context each way). Tiles
  // skinnier than 2:1 (or than the frame itself) are not taken: a strip sees too little
  // around it across its short side.
  const double max_aspect = std::max(2.0, double(std::max(w, h)) / std::min(w, h));
  for (int kx = 1; kx <= 64; ++kx)
    for (int ky = 1; ky <= 64; ++ky) {
      const int tw = tile_length(w, kx, opts.overlap), th = tile_length(h, ky, opts.overlap);
      if ((long long)padded(tw) * padded(th) > opts.max_pixels) continue;
      if ((kx > 1 && tw >= w) || (ky > 1 && th >= h)) continue;  // a needless split
      if (double(std::max(tw, th)) / std::min(tw, th) > max_aspect) continue;
      const long long n = (long long)kx * ky;
      const auto squareness = [](int a, int b) { return double(std::min(a, b)) / std::max(a, b); };
      if (best_tiles < 0 || n < best_tiles ||
          (n == best_tiles && squareness(tw, th) > squareness(best.tile_w, best.tile_h))) {
        best.tile_w = tw;
        best.tile_h = th;
        best.x0 = origins(w, tw, kx);
        best.y0 = origins(h, th, ky);
        best_tiles = n;
      }
    }
  if (best_tiles < 0) throw std::invalid_argument("plan_tiles: no tiling within 64 x 64 tiles");
  return best;
}

float tile_weight(int t, int n, int o, int len, int overlap) {
  if (overlap <= 0) return 1.0f;
  float wgt = 1.0f;
  // Half-pixel offsets keep the weight positive at the tile's very edge.
  if (o > 0) wgt = std::min(wgt, (float(t) + 0.5f) / float(overlap));
  if (o + n < len) wgt = std::min(wgt, (float(n - 1 - t) + 0.5f) / float(overlap));
  return std::max(wgt, 1e-3f);
}

}  // namespace occ::net
