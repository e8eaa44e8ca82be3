#pragma once
// An arena: big Buffers (chunks) suballocated by offset, freed all at once. Tensors from an
// arena are aligned so they can be bound directly, and no single tensor may exceed the
// device's maxStorageBufferRange (128 MiB on lavapipe).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "engine/runtime/buffer.h"
#include "engine/runtime/tensor.h"

namespace occ {

class Context;

class Arena {
 public:
  Arena(Context& ctx, MemoryKind kind, std::string label, uint64_t chunk_bytes = 64ull << 20);

  Tensor tensor(Shape s);
  Tensor tensor(int n, int c, int h, int w) { return tensor(Shape{n, c, h, w}); }
  // Raw aligned bytes (returned as a 1x1x1xN float view of ceil(bytes/4) elements).
  Tensor bytes(uint64_t nbytes);
  void reset();  // forget every allocation (memory is kept for reuse)

  uint64_t used_bytes() const { return used_; }
  uint64_t peak_bytes() const { return peak_; }
  uint64_t reserved_bytes() const;

 private:
  struct Chunk {
    std::unique_ptr<Buffer> buf;
    uint64_t top = 0;
  };
  Context& ctx_;
  MemoryKind kind_;
  std::string label_;
  uint64_t chunk_bytes_;
  uint64_t align_;
  std::vector<Chunk> chunks_;
  uint64_t used_ = 0, peak_ = 0;
};

}  // namespace occ
