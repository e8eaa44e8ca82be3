#include "engine/runtime/arena.h"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "engine/runtime/context.h"

namespace occ {

Arena::Arena(Context& ctx, MemoryKind kind, std::string label, uint64_t chunk_bytes)
    : ctx_(ctx), kind_(kind), label_(std::move(label)), chunk_bytes_(chunk_bytes) {
  align_ = std::max<uint64_t>(256, ctx.limits().minStorageBufferOffsetAlignment);
}

Tensor Arena::tensor(Shape s) {
  uint64_t bytes = std::max<uint64_t>(4, 4 * uint64_t(s.numel()));
  Tensor raw = this->bytes(bytes);
  return Tensor(raw.buffer(), raw.offset(), s);
}

Tensor Arena::bytes(uint64_t nbytes) {
  nbytes = std::max<uint64_t>(4, (nbytes + 3) & ~uint64_t(3));
  if (nbytes > ctx_.limits().maxStorageBufferRange)
    throw std::runtime_error(fmt::format(
        "{}: one tensor of {:.1f} MiB exceeds the device's storage buffer range of {:.1f} MiB",
        label_, nbytes / 1048576.0, ctx_.limits().maxStorageBufferRange / 1048576.0));
  for (auto& ch : chunks_) {
    uint64_t at = (ch.top + align_ - 1) / align_ * align_;
    if (at + nbytes <= ch.buf->size()) {
      ch.top = at + nbytes;
      used_ += nbytes;
      peak_ = std::max(peak_, used_);
      return Tensor(ch.buf.get(), at, Shape{1, 1, 1, int(nbytes / 4)});
    }
  }
  uint64_t size = std::max(chunk_bytes_, nbytes);
  chunks_.push_back({std::make_unique<Buffer>(ctx_, size, kind_,
                                              fmt::format("{} chunk {}", label_, chunks_.size())),
                     nbytes});
  used_ += nbytes;
  peak_ = std::max(peak_, used_);
  return Tensor(chunks_.back().buf.get(), 0, Shape{1, 1, 1, int(nbytes / 4)});
}

void Arena::reset() {
  for (auto& ch : chunks_) ch.top = 0;
  used_ = 0;
}

uint64_t Arena::reserved_bytes() const {
  uint64_t s = 0;
  for (auto& ch : chunks_) s += ch.buf->size();
  return s;
}

}  // namespace occ
