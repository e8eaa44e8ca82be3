#pragma once
// Failing together: a rank that cannot go on (no device, an unreadable sample) must not
// leave the others waiting in a collective. At each agreement point every rank says
// whether it failed, and all of them stop with every failing rank's message.
#include <stdexcept>
#include <string>

#include "dist/communicator.h"

namespace occ::dist {

// Thrown on every rank by agree() when some rank failed: what() names each failing rank
// and its message. Every rank knows it, so the run ends cleanly (rank 0 reports it).
class RankFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Collective: `my_error` empty when this rank is fine. Throws RankFailure on every rank
// when any rank's is not.
void agree(Communicator& comm, const std::string& my_error);

}  // namespace occ::dist
