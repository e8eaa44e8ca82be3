// The process's communicator: MPI's world under mpirun (when built with MPI), else one rank.
#include <fmt/format.h>

#include <cstdio>
#include <cstdlib>

#include "dist/communicator.h"
#include "dist/internal.h"

namespace occ::dist {
namespace {

std::unique_ptr<Communicator>& slot() {
  static std::unique_ptr<Communicator> c;
  return c;
}

}  // namespace

bool built_with_mpi() {
#ifdef OCCFLOW_WITH_MPI
  return true;
#else
  return false;
#endif
}

Communicator& world() {
  auto& c = slot();
  if (c) return *c;
#ifdef OCCFLOW_WITH_MPI
  if (launched_by_mpirun()) {
    c = make_mpi_world();
    return *c;
  }
#else
  if (launcher_size() > 1)
    throw std::runtime_error(fmt::format(
        "started by mpirun with {} ranks, but this occflow was built without MPI: install "
        "Open MPI (apt-get install openmpi-bin libopenmpi-dev, or scripts/setup.sh) and "
        "rebuild (cmake --build build) for distributed training",
        launcher_size()));
#endif
  c = make_single_process();
  return *c;
}

Communicator* started_world() {
  return slot().get();
}

void finalize() {
  slot().reset();
#ifdef OCCFLOW_WITH_MPI
  mpi_finalize();
#endif
}

void abort_all(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
#ifdef OCCFLOW_WITH_MPI
  if (slot() && slot()->distributed()) mpi_abort(code);
#endif
  std::exit(code);
}

}  // namespace occ::dist
