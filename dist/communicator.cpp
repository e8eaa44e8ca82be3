#include "dist/communicator.h"

#include <cstdlib>

namespace occ::dist {
namespace {

// One rank: every collective is the identity.
class SingleProcess final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  int local_rank() const override { return 0; }
  int local_size() const override { return 1; }
  void sum_in_rank_order(std::span<float>) override {}
  std::vector<double> all_gather(std::span<const double> mine) override {
    return {mine.begin(), mine.end()};
  }
  std::vector<std::string> all_gather(const std::string& mine) override { return {mine}; }
  void broadcast(void*, size_t, int) override {}
};

}  // namespace

std::unique_ptr<Communicator> make_single_process() {
  return std::make_unique<SingleProcess>();
}

std::string broadcast_string(Communicator& c, const std::string& s, int root) {
  uint64_t n = s.size();
  c.broadcast(&n, sizeof n, root);
  std::string out = c.rank() == root ? s : std::string(n, '\0');
  c.broadcast(out.data(), n, root);
  return out;
}

bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (const char* e = std::getenv(v); e && *e) return true;
  return false;
}

int launcher_size() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* e = std::getenv(v); e && *e) return std::atoi(e);
  return 1;
}

}  // namespace occ::dist
