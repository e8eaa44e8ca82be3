// The MPI communicator (built when CMake finds MPI). Collectives are non-blocking MPI
// calls completed by a polling wait (dist/communicator.h); sums are taken on the host in
// rank order.
#ifdef OCCFLOW_WITH_MPI
#include <fmt/format.h>
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <thread>

#include "dist/internal.h"

namespace occ::dist {
namespace {

using Clock = std::chrono::steady_clock;

void check(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char msg[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, msg, &len);
  throw std::runtime_error(fmt::format("{}: {}", what, std::string(msg, size_t(len))));
}

class MpiWorld final : public Communicator {
 public:
  MpiWorld() {
    int inited = 0;
    MPI_Initialized(&inited);
    if (!inited) check(MPI_Init(nullptr, nullptr), "MPI_Init");
    // Errors come back as codes (thrown with their text), not as an abort inside MPI.
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    check(MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node_),
          "MPI_Comm_split_type");
    MPI_Comm_rank(node_, &local_rank_);
    MPI_Comm_size(node_, &local_size_);
  }
  ~MpiWorld() override {
    if (node_ != MPI_COMM_NULL) MPI_Comm_free(&node_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  int local_rank() const override { return local_rank_; }
  int local_size() const override { return local_size_; }

  void sum_in_rank_order(std::span<float> data) override {
    if (size_ == 1) return;
    auto t0 = Clock::now();
    const size_t n = data.size(), P = size_t(size_);
    // Rank r owns the slice [lo(r), lo(r + 1)).
    auto lo = [&](size_t r) { return r * n / P; };
    std::vector<int> send_counts(P), send_displs(P), recv_counts(P), recv_displs(P);
    const size_t mine = lo(size_t(rank_) + 1) - lo(size_t(rank_));
    for (size_t r = 0; r < P; ++r) {
      send_counts[r] = count(lo(r + 1) - lo(r));
      send_displs[r] = count(lo(r));
      recv_counts[r] = count(mine);
      recv_displs[r] = count(r * mine);
    }
    slices_.resize(P * mine);
    MPI_Request req;
    check(MPI_Ialltoallv(data.data(), send_counts.data(), send_displs.data(), MPI_FLOAT,
                         slices_.data(), recv_counts.data(), recv_displs.data(), MPI_FLOAT,
                         MPI_COMM_WORLD, &req),
          "MPI_Ialltoallv");
    wait(req, "the gradient sum");
    // The fixed order: rank 0's slice, plus rank 1's, plus rank 2's, ...
    sum_.assign(slices_.begin(), slices_.begin() + long(mine));
    for (size_t r = 1; r < P; ++r)
      for (size_t i = 0; i < mine; ++i) sum_[i] += slices_[r * mine + i];
    std::vector<int> counts(P), displs(P);
    for (size_t r = 0; r < P; ++r) {
      counts[r] = count(lo(r + 1) - lo(r));
      displs[r] = count(lo(r));
    }
    check(MPI_Iallgatherv(sum_.data(), count(mine), MPI_FLOAT, data.data(), counts.data(),
                          displs.data(), MPI_FLOAT, MPI_COMM_WORLD, &req),
          "MPI_Iallgatherv");
    wait(req, "the gradient sum");
    traffic_.bytes += 2 * (n - mine) * sizeof(float);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }

  std::vector<double> all_gather(std::span<const double> mine) override {
    auto t0 = Clock::now();
    std::vector<double> all(mine.size() * size_t(size_));
    MPI_Request req;
    check(MPI_Iallgather(mine.data(), count(mine.size()), MPI_DOUBLE, all.data(),
                         count(mine.size()), MPI_DOUBLE, MPI_COMM_WORLD, &req),
          "MPI_Iallgather");
    wait(req, "an exchange of statistics");
    traffic_.bytes += mine.size() * sizeof(double) * size_t(size_ - 1);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    return all;
  }

  std::vector<std::string> all_gather(const std::string& mine) override {
    std::vector<int> lens(static_cast<size_t>(size_));
    int len = count(mine.size());
    MPI_Request req;
    check(MPI_Iallgather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, MPI_COMM_WORLD, &req),
          "MPI_Iallgather");
    wait(req, "an exchange of messages");
    std::vector<int> displs(static_cast<size_t>(size_));
    int total = 0;
    for (int r = 0; r < size_; ++r) {
      displs[size_t(r)] = total;
      total += lens[size_t(r)];
    }
    std::string buf(size_t(total), '\0');
    check(MPI_Iallgatherv(mine.data(), len, MPI_CHAR, buf.data(), lens.data(), displs.data(),
                          MPI_CHAR, MPI_COMM_WORLD, &req),
          "MPI_Iallgatherv");
    wait(req, "an exchange of messages");
    std::vector<std::string> out;
    for (int r = 0; r < size_; ++r)
      out.push_back(buf.substr(size_t(displs[size_t(r)]), size_t(lens[size_t(r)])));
    return out;
  }

  void broadcast(void* data, size_t bytes, int root) override {
    if (bytes == 0) return;  // the same on every rank
    auto t0 = Clock::now();
    auto* p = static_cast<char*>(data);
    for (size_t off = 0; off < bytes;) {
      const size_t n = std::min(bytes - off, size_t(INT_MAX));
      MPI_Request req;
      check(MPI_Ibcast(p + off, int(n), MPI_BYTE, root, MPI_COMM_WORLD, &req), "MPI_Ibcast");
      wait(req, "a broadcast");
      off += n;
    }
    if (rank_ == root) traffic_.bytes += bytes * size_t(size_ - 1);
    traffic_.seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }

 private:
  static int count(size_t n) {
    if (n > size_t(INT_MAX))
      throw std::runtime_error(fmt::format("MPI: a message of {} elements is too long", n));
    return int(n);
  }

  // Completes a request, sleeping between tests (MPI's own blocking waits spin on a core
  // the other ranks' devices need). After a stop request it waits grace_seconds_ more.
  // Open MPI moves a large message only inside MPI calls, a fragment at a time, so the
  // pauses stay short: long ones stretched the gradient sum (docs/BENCH.md).
  void wait(MPI_Request& req, const char* what) {
    auto pause = std::chrono::microseconds(20);
    bool stopping = false;
    Clock::time_point stop_at;
    for (;;) {
      int done = 0;
      check(MPI_Test(&req, &done, MPI_STATUS_IGNORE), "MPI_Test");
      if (done) return;
      if (!stopping && stop_probe_ && stop_probe_()) {
        stopping = true;
        stop_at = Clock::now();
      }
      if (stopping &&
          std::chrono::duration<double>(Clock::now() - stop_at).count() > grace_seconds_)
        throw PeerTimeout(fmt::format(
            "the other ranks did not reach {} within {:.0f} s of the stop request (a rank may "
            "have died; mpirun names it)",
            what, grace_seconds_));
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(50));
    }
  }

  int rank_ = 0, size_ = 1, local_rank_ = 0, local_size_ = 1;
  MPI_Comm node_ = MPI_COMM_NULL;
  // The gradient sum's buffers, kept from call to call (fresh megabytes each step paid
  // their page faults every time).
  std::vector<float> slices_, sum_;
};

}  // namespace

std::unique_ptr<Communicator> make_mpi_world() {
  return std::make_unique<MpiWorld>();
}

void mpi_finalize() {
  int inited = 0, finalized = 0;
  MPI_Initialized(&inited);
  MPI_Finalized(&finalized);
  if (inited && !finalized) MPI_Finalize();
}

void mpi_abort(int code) {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);  // MPI_Abort does not return; this keeps [[noreturn]] honest
}

}  // namespace occ::dist
#endif
