#include "data/loader.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <numeric>

namespace occ::data {

TrainBatch make_batch(const std::vector<AugmentedSample>& s) {
  TrainBatch b;
  if (s.empty()) return b;
  b.n = int(s.size());
  b.w = s[0].crop1.w;
  b.h = s[0].crop1.h;
  b.rw = s[0].raw1.w;
  b.rh = s[0].raw1.h;
  b.has_flow = std::all_of(s.begin(), s.end(), [](const auto& a) { return a.flow.has_value(); });
  b.has_occ = std::all_of(s.begin(), s.end(), [](const auto& a) { return a.occ.has_value(); });
  const size_t hw = size_t(b.h) * b.w;
  for (const auto& a : s) {
    if (a.crop1.w != b.w || a.crop1.h != b.h || a.raw1.w != b.rw || a.raw1.h != b.rh)
      throw std::invalid_argument("make_batch: samples differ in crop or window size");
    auto put = [](std::vector<float>& dst, const std::vector<float>& src) {
      dst.insert(dst.end(), src.begin(), src.end());
    };
    put(b.img1, a.in1.data);
    put(b.img2, a.in2.data);
    put(b.crop1, a.crop1.data);
    put(b.crop2, a.crop2.data);
    put(b.raw1, a.raw1.data);
    put(b.raw2, a.raw2.data);
    b.p0.push_back(float(a.p0x));
    b.p0.push_back(float(a.p0y));
    if (b.has_flow) {
      put(b.flow, a.flow->data);
      for (size_t i = 0; i < hw; ++i) b.valid.push_back(a.flow->valid[i] ? 1.f : 0.f);
    }
    if (b.has_occ)
      for (size_t i = 0; i < hw; ++i) b.occ.push_back(a.occ->data[i] ? 1.f : 0.f);
    b.names.push_back(a.name);
  }
  return b;
}

Loader::Loader(std::shared_ptr<const Dataset> ds, LoaderConfig cfg, uint64_t first_step)
    : ds_(std::move(ds)), cfg_(std::move(cfg)), next_claim_(first_step), next_out_(first_step) {
  if (!ds_ || ds_->size() == 0) throw DataError("loader: empty dataset");
  if (cfg_.batch < 1)
    throw DataError(fmt::format("loader: batch must be >= 1, got {}", cfg_.batch));
  if (ds_->size() < size_t(cfg_.batch))
    throw DataError(fmt::format("loader: {} has {} samples, fewer than one batch of {}",
                                ds_->name(), ds_->size(), cfg_.batch));
  if (cfg_.shards < 1 || cfg_.shard < 0 || cfg_.shard >= cfg_.shards ||
      cfg_.batch % cfg_.shards != 0)
    throw DataError(fmt::format("loader: batch {} does not split into {} equal parts (part {})",
                                cfg_.batch, cfg_.shards, cfg_.shard));
  per_epoch_ = ds_->size() / size_t(cfg_.batch);
  rw_ = cfg_.raw_w;
  rh_ = cfg_.raw_h;
  if (rw_ <= 0 || rh_ <= 0) {
    Sample first = ds_->get(0);
    raw_window_size(cfg_.augment, first.img1.w, first.img1.h, rw_, rh_);
  }
  if (rw_ < cfg_.augment.crop_w || rh_ < cfg_.augment.crop_h)
    throw DataError(fmt::format("loader: raw window {}x{} is smaller than the crop {}x{}", rw_, rh_,
                                cfg_.augment.crop_w, cfg_.augment.crop_h));
  cfg_.queue_depth = std::max(1, cfg_.queue_depth);
  for (int t = 0; t < cfg_.threads; ++t) threads_.emplace_back([this] { worker(); });
}

Loader::~Loader() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

TrainBatch Loader::build(uint64_t step) const {
  const uint64_t epoch = step / per_epoch_, k = step % per_epoch_;
  // The epoch's order: a Fisher-Yates shuffle seeded by (seed, epoch).
  std::vector<size_t> order(ds_->size());
  std::iota(order.begin(), order.end(), size_t(0));
  if (cfg_.shuffle) {
    Rng rng(derive_seed(cfg_.seed, epoch, 0x5348554646ull));
    for (size_t i = order.size() - 1; i > 0; --i)
      std::swap(order[i], order[size_t(rng.uniform_int(0, int64_t(i)))]);
  }
  std::vector<AugmentedSample> samples;
  std::vector<std::string> skipped;
  const int part = cfg_.batch / cfg_.shards;
  for (int j = cfg_.shard * part; j < (cfg_.shard + 1) * part; ++j)
    samples.push_back(load_slot(order, k * size_t(cfg_.batch) + size_t(j), epoch, skipped));
  TrainBatch b = make_batch(samples);
  b.epoch = epoch;
  b.step = step;
  b.skipped = std::move(skipped);
  return b;
}

AugmentedSample Loader::load_slot(const std::vector<size_t>& order, size_t pos, uint64_t epoch,
                                  std::vector<std::string>& skipped) const {
  // Without skip_bad_samples the first failure is the batch's error. With it, the order's
  // next samples (wrapping) stand in, so the replacement depends on (seed, step) only.
  const size_t tries = cfg_.skip_bad_samples ? order.size() : 1;
  for (size_t t = 0; t < tries; ++t) {
    const size_t idx = order[(pos + t) % order.size()];
    try {
      Rng rng(derive_seed(cfg_.seed, epoch, idx, 0x415547ull));
      return augment(ds_->get(idx), cfg_.augment, rw_, rh_, rng);
    } catch (const DataError& e) {
      if (!cfg_.skip_bad_samples) throw;
      skipped.push_back(fmt::format("sample {}: {}", idx, e.what()));
    }
  }
  throw DataError(
      fmt::format("loader: no sample of {} could be read ({} tried)", ds_->name(), order.size()));
}

void Loader::worker() {
  for (;;) {
    uint64_t step;
    {
      std::unique_lock<std::mutex> lk(mu_);
      // next_claim_ >= next_out_ always; the difference cannot overflow where a sum would.
      cv_.wait(lk, [&] { return stop_ || next_claim_ - next_out_ < uint64_t(cfg_.queue_depth); });
      if (stop_) return;
      step = next_claim_++;
    }
    TrainBatch b;
    std::exception_ptr err;
    try {
      b = build(step);
    } catch (...) {
      err = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (err)
        failed_[step] = err;
      else
        ready_[step] = std::move(b);
    }
    cv_.notify_all();
  }
}

TrainBatch Loader::next() {
  if (threads_.empty()) return build(next_out_++);
  std::unique_lock<std::mutex> lk(mu_);
  const auto have = [&] { return ready_.count(next_out_) || failed_.count(next_out_); };
  while (!cv_.wait_for(lk, std::chrono::milliseconds(100), have))
    if (cfg_.interrupted && cfg_.interrupted()) throw LoaderInterrupted();
  const uint64_t step = next_out_++;
  if (auto f = failed_.find(step); f != failed_.end()) {
    std::exception_ptr e = f->second;
    failed_.erase(f);
    lk.unlock();
    cv_.notify_all();
    std::rethrow_exception(e);
  }
  TrainBatch b = std::move(ready_[step]);
  ready_.erase(step);
  lk.unlock();
  cv_.notify_all();
  return b;
}

}  // namespace occ::data
