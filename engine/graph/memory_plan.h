#pragma once
// Lifetime-based memory planning for a static graph: every block lives over an interval
// of schedule steps; blocks whose intervals do not overlap may share bytes. Greedy
// first-fit placement by decreasing size (the usual offline heuristic), aligned offsets.
#include <cstdint>
#include <vector>

namespace occ {

struct PlanBlock {
  uint64_t bytes = 0;
  int first = 0, last = 0;  // inclusive schedule steps
  uint64_t offset = 0;      // set by plan_memory
};

// Assigns offsets; returns the peak size (bytes of the shared buffer).
uint64_t plan_memory(std::vector<PlanBlock>& blocks, uint64_t alignment);

}  // namespace occ
