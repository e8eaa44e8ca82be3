#pragma once
// Background loading: worker threads decode and augment whole batches ahead of the trainer
// into a bounded queue. Every batch is a pure function of (seed, batch number): the epoch's
// sample order comes from (seed, epoch) and each sample's augmentation RNG from
// (seed, epoch, dataset index), and batches are handed out strictly in order, so any
// thread count (0 = load on the caller's thread) yields bit-identical batches.
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "data/augment.h"
#include "data/dataset.h"

namespace occ::data {

// NCHW planar float batches, ready to upload.
struct TrainBatch {
  int n = 0, h = 0, w = 0;          // crop size
  int rh = 0, rw = 0;               // raw window size
  std::vector<float> img1, img2;    // network input (jittered), n x 3 x h x w
  std::vector<float> crop1, crop2;  // un-jittered crops, n x 3 x h x w
  std::vector<float> raw1, raw2;    // raw windows, n x 3 x rh x rw
  std::vector<float> p0;            // n x 2: crop offset in the window, x then y
  bool has_flow = false;            // every sample had ground truth
  std::vector<float> flow;          // n x 2 x h x w
  std::vector<float> valid;         // n x 1 x h x w, 1 = flow known
  bool has_occ = false;
  std::vector<float> occ;  // n x 1 x h x w, 1 = occluded
  std::vector<std::string> names;
  uint64_t epoch = 0, step = 0;  // step = batch number since the start
  // With LoaderConfig::skip_bad_samples: one "sample I: reason" per sample that failed to load
  // and was replaced by the next readable one of the epoch's order.
  std::vector<std::string> skipped;
};

// Thrown by Loader::next() when LoaderConfig::interrupted says so while it waits.
class LoaderInterrupted : public std::runtime_error {
 public:
  LoaderInterrupted() : std::runtime_error("loader: interrupted while waiting for a batch") {}
};

TrainBatch make_batch(const std::vector<AugmentedSample>& samples);

struct LoaderConfig {
  int batch = 4;  // the global batch
  // Data parallelism: this loader yields part `shard` of `shards` equal, disjoint parts of
  // every global batch (samples [shard * batch / shards, (shard + 1) * batch / shards)), so
  // the parts of all ranks put together are the batch one process would load.
  int shard = 0, shards = 1;
  uint64_t seed = 0;
  int threads = 2;      // 0 = synchronous
  int queue_depth = 4;  // batches prepared ahead at most
  bool shuffle = true;
  AugmentConfig augment;
  int raw_w = 0, raw_h = 0;  // 0: raw_window_size() of the first sample's frames
  // A sample that fails to load (DataError) is replaced by the next readable sample of the
  // epoch's order and reported in TrainBatch::skipped, instead of failing the batch.
  bool skip_bad_samples = false;
  // Polled while next() waits for a worker (a stop signal, say); true makes next() throw
  // LoaderInterrupted, so a stuck read never holds the caller forever.
  std::function<bool()> interrupted;
};

class Loader {
 public:
  Loader(std::shared_ptr<const Dataset> ds, LoaderConfig cfg, uint64_t first_step = 0);
  ~Loader();
  Loader(const Loader&) = delete;
  Loader& operator=(const Loader&) = delete;

  // The next batch of an endless stream (epochs roll over; a partial last batch is
  // dropped). Rethrows a worker's error (e.g. a DataError for a corrupt file).
  TrainBatch next();
  size_t batches_per_epoch() const { return per_epoch_; }
  int raw_w() const { return rw_; }
  int raw_h() const { return rh_; }
  // What next() will return for a step, computed directly (used by workers and tests).
  TrainBatch build(uint64_t step) const;

 private:
  void worker();
  AugmentedSample load_slot(const std::vector<size_t>& order, size_t pos, uint64_t epoch,
                            std::vector<std::string>& skipped) const;

  std::shared_ptr<const Dataset> ds_;
  LoaderConfig cfg_;
  int rw_ = 0, rh_ = 0;
  size_t per_epoch_ = 0;

  std::mutex mu_;
  std::condition_variable cv_;
  uint64_t next_claim_, next_out_;
  std::map<uint64_t, TrainBatch> ready_;
  std::map<uint64_t, std::exception_ptr> failed_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace occ::data
