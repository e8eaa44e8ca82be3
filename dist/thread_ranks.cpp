// Ranks as threads of one process (dist/communicator.h, run_thread_ranks): the collectives
// meet at a barrier and read each other's buffers directly. Sums are taken in rank order
// exactly as the MPI communicator takes them (rank r sums its slice: rank 0's values, plus
// rank 1's, ...), so N thread ranks give the bits of N MPI ranks.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <exception>
#include <mutex>
#include <thread>

#include "dist/communicator.h"

namespace occ::dist {
namespace {

using Clock = std::chrono::steady_clock;

// Thrown on the other ranks when one rank's body threw (its exception is the one reported).
class RankFailed : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// What the ranks share: a reusable barrier and each rank's published buffer.
struct Group {
  explicit Group(int n) : size(n), ptrs(size_t(n)), bytes(size_t(n)) {}
  const int size;
  std::mutex m;
  std::condition_variable cv;
  int arrived = 0;
  uint64_t generation = 0;
  bool failed = false;  // a rank's body threw: every wait ends
  std::vector<const void*> ptrs;
  std::vector<size_t> bytes;

  void fail() {
    std::lock_guard<std::mutex> lock(m);
    failed = true;
    cv.notify_all();
  }
};

class ThreadRank final : public Communicator {
 public:
  ThreadRank(std::shared_ptr<Group> g, int rank) : g_(std::move(g)), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return g_->size; }
  int local_rank() const override { return rank_; }
  int local_size() const override { return g_->size; }

  void sum_in_rank_order(std::span<float> data) override {
    if (g_->size == 1) return;
    auto t0 = Clock::now();
    const size_t n = data.size(), P = size_t(g_->size);
    auto lo = [&](size_t r) { return r * n / P; };
    publish(data.data(), n * sizeof(float));
    barrier("the gradient sum");
    // This rank's slice, summed in rank order (as MpiWorld: slice 0, plus 1, plus 2 ...).
    const size_t a = lo(size_t(rank_)), mine = lo(size_t(rank_) + 1) - a;
    const float* first = static_cast<const float*>(g_->ptrs[0]) + a;
    sum_.assign(first, first + mine);
    for (size_t r = 1; r < P; ++r) {
      const float* src = static_cast<const float*>(g_->ptrs[r]) + a;
      for (size_t i = 0; i < mine; ++i) sum_[i] += src[i];
    }
    barrier("the gradient sum");  // every slice summed: nobody reads `data` any more
    publish(sum_.data(), mine * sizeof(float));
    barrier("the gradient sum");
    for (size_t r = 0; r < P; ++r)
      std::memcpy(data.data() + lo(r), g_->ptrs[r], (lo(r + 1) - lo(r)) * sizeof(float));
    barrier("the gradient sum");  // every rank has copied: the sums may be overwritten
    traffic_.bytes += 2 * (n - mine) * sizeof(float);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }

  std::vector<double> all_gather(std::span<const double> mine) override {
    auto t0 = Clock::now();
    publish(mine.data(), mine.size_bytes());
    barrier("an exchange of statistics");
    std::vector<double> all(mine.size() * size_t(g_->size));
    for (int r = 0; r < g_->size; ++r)
      std::memcpy(all.data() + size_t(r) * mine.size(), g_->ptrs[size_t(r)], mine.size_bytes());
    barrier("an exchange of statistics");
    traffic_.bytes += mine.size_bytes() * size_t(g_->size - 1);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    return all;
  }

  std::vector<std::string> all_gather(const std::string& mine) override {
    publish(mine.data(), mine.size());
    barrier("an exchange of messages");
    std::vector<std::string> out;
    for (int r = 0; r < g_->size; ++r)
      out.emplace_back(static_cast<const char*>(g_->ptrs[size_t(r)]), g_->bytes[size_t(r)]);
    barrier("an exchange of messages");
    return out;
  }

  void broadcast(void* data, size_t bytes, int root) override {
    if (bytes == 0) return;
    auto t0 = Clock::now();
    publish(data, bytes);
    barrier("a broadcast");
    if (rank_ != root) std::memcpy(data, g_->ptrs[size_t(root)], bytes);
    barrier("a broadcast");
    if (rank_ == root) traffic_.bytes += bytes * size_t(g_->size - 1);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }

 private:
  void publish(const void* p, size_t bytes) {
    g_->ptrs[size_t(rank_)] = p;  // read by the others only between two barriers
    g_->bytes[size_t(rank_)] = bytes;
  }

  // Waits until every rank arrives. After a stop request it waits grace_seconds_ more,
  // then gives up with PeerTimeout; a rank whose body threw ends every wait (RankFailed).
  void barrier(const char* what) {
    std::unique_lock<std::mutex> lock(g_->m);
    if (g_->failed) throw RankFailed("another rank failed");
    const uint64_t gen = g_->generation;
    if (++g_->arrived == g_->size) {
      g_->arrived = 0;
      ++g_->generation;
      g_->cv.notify_all();
      return;
    }
    bool stopping = false;
    Clock::time_point stop_at;
    while (g_->generation == gen) {
      if (g_->failed) throw RankFailed("another rank failed");
      g_->cv.wait_for(lock, std::chrono::milliseconds(5));
      if (g_->generation != gen) break;
      if (!stopping && stop_probe_) {
        lock.unlock();
        stopping = stop_probe_();
        lock.lock();
        if (stopping) stop_at = Clock::now();
      }
      if (stopping &&
          std::chrono::duration<double>(Clock::now() - stop_at).count() > grace_seconds_) {
        g_->failed = true;
        g_->cv.notify_all();
        throw PeerTimeout(
            fmt::format("the other ranks did not reach {} within {:.0f} s of the stop request",
                        what, grace_seconds_));
      }
    }
  }

  std::shared_ptr<Group> g_;
  const int rank_;
  std::vector<float> sum_;  // this rank's slice of the gradient sum, kept from call to call
};

}  // namespace

void run_thread_ranks(int n, const std::function<void(Communicator&)>& body) {
  if (n < 1) throw std::invalid_argument(fmt::format("run_thread_ranks: {} ranks", n));
  auto g = std::make_shared<Group>(n);
  std::vector<std::unique_ptr<Communicator>> ranks;
  for (int r = 0; r < n; ++r) ranks.push_back(std::make_unique<ThreadRank>(g, r));
  std::vector<std::exception_ptr> errors(static_cast<size_t>(n));
  auto run = [&](int r) {
    try {
      body(*ranks[size_t(r)]);
    } catch (...) {
      errors[size_t(r)] = std::current_exception();
      g->fail();
    }
  };
  std::vector<std::thread> threads;
  for (int r = 1; r < n; ++r) threads.emplace_back(run, r);
  run(0);  // rank 0 on the calling thread
  for (auto& t : threads) t.join();
  // The first rank's own error; a RankFailed only says that another rank threw.
  std::exception_ptr first;
  for (const auto& e : errors) {
    if (!e) continue;
    try {
      std::rethrow_exception(e);
    } catch (const RankFailed&) {
      if (!first) first = e;
      continue;
    } catch (...) {
      std::rethrow_exception(e);
    }
  }
  if (first) std::rethrow_exception(first);
}

}  // namespace occ::dist
