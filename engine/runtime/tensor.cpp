#include "engine/runtime/tensor.h"

#include <fmt/format.h>

#include <stdexcept>

namespace occ {

std::string Shape::str() const {
  return fmt::format("{}x{}x{}x{}", n, c, h, w);
}

Tensor::Tensor(Buffer* buf, uint64_t offset, Shape s)
    : buf_(buf), offset_(offset), shape_(s), cstride_(s.hw()), nstride_(s.c * s.hw()) {}

uint64_t Tensor::byte_extent() const {
  if (numel() == 0) return 0;
  return 4 * uint64_t((shape_.n - 1) * nstride_ + (shape_.c - 1) * cstride_ + shape_.hw());
}

Tensor Tensor::channels(int c0, int count) const {
  if (c0 < 0 || count < 0 || c0 + count > shape_.c)
    throw std::out_of_range(
        fmt::format("channel slice [{}, {}) of a {}-channel tensor", c0, c0 + count, shape_.c));
  Tensor t = *this;
  t.offset_ += 4 * uint64_t(c0 * cstride_);
  t.shape_.c = count;
  return t;
}

Tensor Tensor::batch(int n0, int count) const {
  if (n0 < 0 || count < 0 || n0 + count > shape_.n)
    throw std::out_of_range(
        fmt::format("batch slice [{}, {}) of a batch of {}", n0, n0 + count, shape_.n));
  Tensor t = *this;
  t.offset_ += 4 * uint64_t(n0 * nstride_);
  t.shape_.n = count;
  if (count <= 1 && contiguous()) t.nstride_ = t.shape_.c * t.cstride_;
  return t;
}

Tensor Tensor::reshaped(Shape s) const {
  if (!contiguous() || s.numel() != numel())
    throw std::invalid_argument(fmt::format("cannot reshape {} (contiguous: {}) to {}",
                                            shape_.str(), contiguous(), s.str()));
  return Tensor(buf_, offset_, s);
}

}  // namespace occ
