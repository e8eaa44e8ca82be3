#include "train/ranks.h"

#include <fmt/format.h>

#include <cstdlib>
#include <thread>

#include "engine/runtime/context.h"
#include "engine/runtime/lavapipe_width.h"

namespace occ::train {
namespace {

nlohmann::json comparable(const TrainConfig& cfg) {
  nlohmann::json j = cfg.to_json();
  j.erase("device");
  return j;
}

}  // namespace

std::string config_mismatch(dist::Communicator& comm, const TrainConfig& cfg) {
  if (!comm.distributed()) return {};
  const nlohmann::json mine = comparable(cfg);
  const nlohmann::json root = nlohmann::json::parse(dist::broadcast_string(comm, mine.dump()));
  if (root == mine) return {};
  std::string fields;
  for (auto it = root.begin(); it != root.end(); ++it)
    if (!mine.contains(it.key()) || mine[it.key()] != it.value())
      fields += (fields.empty() ? "" : ", ") + it.key();
  return fmt::format(
      "its training configuration differs from rank 0's in: {} (every rank must run the same "
      "configuration)",
      fields.empty() ? "(field set)" : fields);
}

std::string device_for_rank(const std::string& device, const dist::Communicator& comm) {
  if (device != "local-rank") return device;
  const std::vector<DeviceInfo> infos = Context::list_devices();
  std::vector<uint32_t> gpus;
  for (const RankedDevice& d : Context::device_order(infos)) {
    const std::string& type = infos.at(d.index).type;
    if (type == "discrete" || type == "integrated") gpus.push_back(d.index);
  }
  if (gpus.empty()) return {};
  return std::to_string(gpus[size_t(comm.local_rank()) % gpus.size()]);
}

void share_cores(const dist::Communicator& comm) {
  share_cores(comm.local_size());
}

void share_cores(int ranks_on_node) {
  if (ranks_on_node <= 1 || std::getenv("LP_NUM_THREADS")) return;
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const unsigned each = std::max(1u, cores / unsigned(ranks_on_node));
  // One core a rank: no worker threads (0), so each dispatch runs on the rank's own
  // submitting thread instead of waking a worker and waiting for it (docs/BENCH.md).
  setenv("LP_NUM_THREADS", std::to_string(each == 1 ? 0 : each).c_str(), 0);
}

void run_thread_ranks_on_cores(int n, const std::function<void(dist::Communicator&)>& body) {
  share_cores(n);
  prepare_lavapipe_width();  // it sets environment variables: once, before the threads
  dist::run_thread_ranks(n, body);
}

std::string rank_layout_hint(const std::string& device_type, int batch, unsigned cores) {
  if (device_type != "cpu" || cores < 2 || batch % int(cores) != 0) return {};
  return fmt::format(
      "no GPU here: `occflow train --ranks {} ...` trains on one rank a core (threads of this "
      "process), faster than one rank on lavapipe's threads (docs/TRAINING.md)",
      cores);
}

std::string stop_timeout_warning() {
  if (!std::getenv("OMPI_COMM_WORLD_SIZE")) return {};  // not Open MPI's mpirun
  const char* t = std::getenv("OMPI_MCA_odls_base_sigkill_timeout");
  const int seconds = t ? std::atoi(t) : 1;
  if (seconds >= 10) return {};
  return fmt::format(
      "mpirun kills the ranks {} s after it forwards SIGINT/SIGTERM, too soon to write the "
      "final checkpoint; run mpirun with --mca odls_base_sigkill_timeout 30 (the last "
      "periodic checkpoint is kept either way)",
      seconds);
}

StepControl exchange_control(dist::Communicator& comm, bool stop, int signal,
                             const std::string& error) {
  StepControl c;
  if (!comm.distributed()) {
    c.stop = stop;
    c.signal = signal;
    c.errors = error;
    return c;
  }
  const double mine[3] = {stop ? 1.0 : 0.0, double(signal), error.empty() ? 0.0 : 1.0};
  const std::vector<double> all = comm.all_gather(mine);
  bool failed = false;
  for (int r = 0; r < comm.size(); ++r) {
    c.stop = c.stop || all[size_t(3 * r)] > 0;
    if (!c.signal) c.signal = int(all[size_t(3 * r + 1)]);
    failed = failed || all[size_t(3 * r + 2)] > 0;
  }
  if (failed) {
    try {
      dist::agree(comm, error);
    } catch (const dist::RankFailure& e) {
      c.errors = e.what();
    }
  }
  return c;
}

}  // namespace occ::train
