#pragma once
// A small portable generator (SplitMix64) and Box-Muller normals: the same seed gives
// the same numbers on every platform and standard library (std:: distributions do not).
#include <cmath>
#include <cstdint>
#include <string>

namespace occ::net {

class SplitMix {
 public:
  explicit SplitMix(uint64_t seed) : s_(seed) {}
  uint64_t next() {
    uint64_t z = (s_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double normal() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    double u1 = 0;
    while (u1 <= 1e-300) u1 = uniform();
    double u2 = uniform();
    double r = std::sqrt(-2.0 * std::log(u1)), t = 6.283185307179586 * u2;
    spare_ = r * std::sin(t);
    have_spare_ = true;
    return r * std::cos(t);
  }
  uint64_t state() const { return s_; }
  void set_state(uint64_t s) {
    s_ = s;
    have_spare_ = false;
  }

 private:
  uint64_t s_;
  double spare_ = 0;
  bool have_spare_ = false;
};

}  // namespace occ::net
