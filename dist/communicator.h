#pragma once
// The ranks of a data-parallel training run (docs/TRAINING.md, "Training on several
// devices"): one process a rank, each with the whole model on its own device. Under
// mpirun (in a build with MPI) world() is MPI's world; otherwise it is one rank.
//
// Every collective here is deterministic: sums are taken on the host in rank order
// (0, 1, ..., size - 1), never in MPI_Allreduce's unspecified order, so two runs with the
// same number of ranks are bit-identical. Waits poll with short sleeps (a waiting rank
// leaves the cores to the ranks still computing) and end with PeerTimeout when a stop was
// requested and the other ranks do not arrive within the grace period: a dead rank never
// holds the others forever.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace occ::dist {

// Thrown on every rank when a collective outwaits its grace period after a stop request.
class PeerTimeout : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// What the collectives moved: for the `bench` figures and the training log.
struct Traffic {
  double seconds = 0;  // wall time inside collectives (waiting included)
  uint64_t bytes = 0;  // bytes this rank sent
  void clear() { *this = {}; }
};

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // This rank's place among the ranks of its node, and their number.
  virtual int local_rank() const = 0;
  virtual int local_size() const = 0;
  bool is_root() const { return rank() == 0; }
  bool distributed() const { return size() > 1; }

  // Sums `data` over the ranks in place, in rank order (every rank gets the same bits):
  // a reduce-scatter (each rank sums its slice of every rank's data) and an all-gather.
  virtual void sum_in_rank_order(std::span<float> data) = 0;
  // Every rank's `mine` (all the same length), rank-major.
  virtual std::vector<double> all_gather(std::span<const double> mine) = 0;
  // Every rank's string, by rank.
  virtual std::vector<std::string> all_gather(const std::string& mine) = 0;
  // Root's bytes to every rank (`data` has `bytes` bytes on every rank).
  virtual void broadcast(void* data, size_t bytes, int root = 0) = 0;

  // Polled while a collective waits: true once a stop was requested (SIGINT, SIGTERM).
  void set_stop_probe(std::function<bool()> probe) { stop_probe_ = std::move(probe); }
  // How long a wait may go on after a stop request before it gives up (PeerTimeout).
  void set_grace_seconds(double s) { grace_seconds_ = s; }

  const Traffic& traffic() const { return traffic_; }
  Traffic& traffic() { return traffic_; }

 protected:
  std::function<bool()> stop_probe_;
  double grace_seconds_ = 10;
  Traffic traffic_;
};

// A broadcast of a whole vector's contents from the root (sizes must already agree).
template <class T>
void broadcast_vector(Communicator& c, std::vector<T>& v, int root = 0) {
  c.broadcast(v.data(), v.size() * sizeof(T), root);
}
// A string from the root to every rank.
std::string broadcast_string(Communicator& c, const std::string& s, int root = 0);

// A communicator of this process alone.
std::unique_ptr<Communicator> make_single_process();

// Runs body on n ranks that are threads of this process (rank 0 on the calling thread),
// each with its own communicator; their collectives give the bits of n MPI ranks. Returns
// when every rank's body has returned; if one threw, the others' waiting collectives end
// and the first rank's exception is rethrown here.
void run_thread_ranks(int n, const std::function<void(Communicator&)>& body);

// True when this process was started by mpirun (Open MPI, MPICH, PMIx or Slurm's PMI set
// the rank in the environment), whether or not this build has MPI.
bool launched_by_mpirun();
// Whether this build has the MPI communicator.
bool built_with_mpi();

// The process's communicator: MPI's world when launched by mpirun with MPI built in
// (initialising MPI on first use), else a single rank. A build without MPI started by
// mpirun with more than one rank is an error that says how to get the distributed mode.
Communicator& world();
// world() if something asked for it already, else null (starts nothing).
Communicator* started_world();
// Ends MPI cleanly at exit (a no-op without MPI or when it was never started).
void finalize();
// Ends every rank now with `code` (MPI_Abort), after `message` went to stderr; without MPI
// this is std::exit.
[[noreturn]] void abort_all(int code);

}  // namespace occ::dist
