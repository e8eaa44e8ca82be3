#pragma once
// A fixed set of threads running queued tasks in order of submission: KernelCache builds
// compute pipelines on it, so that a graph's pipelines compile side by side while the
// recorder goes on (lavapipe compiles each pipeline on the calling thread).
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace occ {

class TaskPool {
 public:
  // threads 0: std::thread::hardware_concurrency() (at least 1).
  explicit TaskPool(unsigned threads = 0);
  ~TaskPool();  // runs what is queued, then joins
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  void submit(std::function<void()> task);
  unsigned threads() const { return unsigned(workers_.size()); }

 private:
  void work();
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace occ
