#pragma once
// A float32 NCHW view into a Buffer: (buffer, byte offset, shape, channel and batch strides).
// Rows are contiguous (w stride 1, h stride w); channel and batch strides may be larger, so
// a channel slice of a bigger tensor (a dense block's concat) is a Tensor too.
#include <cstdint>
#include <string>

namespace occ {

class Buffer;

struct Shape {
  int n = 1, c = 1, h = 1, w = 1;
  int64_t numel() const { return int64_t(n) * c * h * w; }
  int64_t hw() const { return int64_t(h) * w; }
  bool operator==(const Shape&) const = default;
  std::string str() const;
};

class Tensor {
 public:
  Tensor() = default;
  // A contiguous tensor at byte offset `offset` of `buf`.
  Tensor(Buffer* buf, uint64_t offset, Shape s);

  Buffer* buffer() const { return buf_; }
  uint64_t offset() const { return offset_; }  // bytes
  const Shape& shape() const { return shape_; }
  int n() const { return shape_.n; }
  int c() const { return shape_.c; }
  int h() const { return shape_.h; }
  int w() const { return shape_.w; }
  int64_t numel() const { return shape_.numel(); }
  int64_t cstride() const { return cstride_; }  // elements between channels
  int64_t nstride() const { return nstride_; }  // elements between samples
  bool defined() const { return buf_ != nullptr; }
  bool contiguous() const { return cstride_ == shape_.hw() && nstride_ == shape_.c * cstride_; }
  // Bytes from the first to one past the last element.
  uint64_t byte_extent() const;

  Tensor channels(int c0, int count) const;  // channel slice [c0, c0 + count)
  Tensor batch(int n0, int count) const;     // sample slice [n0, n0 + count)
  Tensor reshaped(Shape s) const;            // same elements, contiguous tensors only

 private:
  Buffer* buf_ = nullptr;
  uint64_t offset_ = 0;
  Shape shape_;
  int64_t cstride_ = 0, nstride_ = 0;
};

}  // namespace occ
