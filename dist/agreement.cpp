#include "dist/agreement.h"

#include <fmt/format.h>

namespace occ::dist {

void agree(Communicator& comm, const std::string& my_error) {
  if (!comm.distributed()) {
    if (!my_error.empty()) throw RankFailure(my_error);
    return;
  }
  const std::vector<std::string> all = comm.all_gather(my_error);
  std::string msg;
  for (size_t r = 0; r < all.size(); ++r)
    if (!all[r].empty()) msg += fmt::format("{}rank {}: {}", msg.empty() ? "" : "\n", r, all[r]);
  if (!msg.empty()) throw RankFailure(msg);
}

}  // namespace occ::dist
