#include "engine/graph/memory_plan.h"

#include <algorithm>
#include <numeric>

namespace occ {

uint64_t plan_memory(std::vector<PlanBlock>& blocks, uint64_t alignment) {
  std::vector<size_t> order(blocks.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return blocks[a].bytes > blocks[b].bytes; });
  struct Placed {
    uint64_t lo, hi;
    int first, last;
  };
  std::vector<Placed> placed;
  uint64_t peak = 0;
  for (size_t i : order) {
    PlanBlock& b = blocks[i];
    uint64_t size = (b.bytes + alignment - 1) / alignment * alignment;
    // Live neighbours sorted by offset; take the first gap that fits.
    std::vector<Placed> live;
    for (const auto& p : placed)
      if (p.first <= b.last && b.first <= p.last) live.push_back(p);
    std::sort(live.begin(), live.end(),
              [](const Placed& a, const Placed& c) { return a.lo < c.lo; });
    uint64_t at = 0;
    for (const auto& p : live) {
      if (at + size <= p.lo) break;
      at = std::max(at, p.hi);
    }
    b.offset = at;
    placed.push_back({at, at + size, b.first, b.last});
    peak = std::max(peak, at + size);
  }
  return peak;
}

}  // namespace occ
