#pragma once
// Host <-> tensor copies in NCHW order, honouring views. Mapped memory is copied directly;
// device-local memory goes through a staging buffer. Call only while no work is in flight
// (Recorder::run waits for completion).
#include <vector>

#include "engine/runtime/tensor.h"

namespace occ {

class Buffer;

class Context;

void upload(Context& ctx, const Tensor& t, const float* host);
void upload(Context& ctx, const Tensor& t, const std::vector<float>& host);
void download(Context& ctx, const Tensor& t, float* host);
std::vector<float> download(Context& ctx, const Tensor& t);
void fill(Context& ctx, const Tensor& t, float value);  // host-side fill (poisoning in tests)

// Fills a whole buffer with zeros (a memset when mapped, else one device fill).
void zero_buffer(Context& ctx, Buffer& b);

}  // namespace occ
