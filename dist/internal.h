#pragma once
// Shared between dist/'s files (not part of its interface).
#include <memory>

#include "dist/communicator.h"

namespace occ::dist {

// The world size the launcher announced in the environment (1 when none did).
int launcher_size();

#ifdef OCCFLOW_WITH_MPI
// Initialises MPI (once) and returns its world.
std::unique_ptr<Communicator> make_mpi_world();
void mpi_finalize();
[[noreturn]] void mpi_abort(int code);
#endif

}  // namespace occ::dist
