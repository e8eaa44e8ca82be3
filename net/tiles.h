#pragma once
// Frames larger than one graph should hold (a 4K frame's input tensors pass lavapipe's
// 128 MiB storage-buffer range, and its activations take several GB) are predicted in
// overlapping tiles of one size (one graph, built once) whose flows are blended with
// linear ramps across each overlap, so no seam shows: the flow at a pixel comes from the
// tiles that see it with the most context around it.
#include <vector>

namespace occ::net {

struct TileOptions {
  // Tile when the frame padded to multiples of 64 has more pixels than this. The default,
  // 1920 x 1088 (a padded 1080p frame), is the largest whose correlation binding fits
  // lavapipe's 128 MiB storage-buffer range (126 MiB; 1984 x 1152 needs 138 MiB).
  int max_pixels = 1920 * 1088;
  int overlap = 128;  // pixels shared by neighbouring tiles (the blend's ramp)
};

struct TilePlan {
  int tile_w = 0, tile_h = 0;
  std::vector<int> x0, y0;  // tile origins along each axis (tiles = x0.size() * y0.size())
  bool tiled() const { return x0.size() * y0.size() > 1; }
};

// The fewest tiles of one size, each (padded) within max_pixels, overlapping by at least
// `overlap`; a single tile of the frame itself when it fits.
TilePlan plan_tiles(int w, int h, const TileOptions& opts);

// Blend weight of a pixel at offset t inside a tile of length n starting at origin o along
// a frame of length len: ramps up over the overlap on sides that border another tile.
float tile_weight(int t, int n, int o, int len, int overlap);

}  // namespace occ::net
