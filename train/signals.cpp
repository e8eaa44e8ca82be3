#include "train/signals.h"

#include <csignal>

namespace occ::train {
namespace {
volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_stop(int sig) {
  g_signal = sig;
}
}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
bool stop_requested() {
  return g_signal != 0;
}
int stop_signal() {
  return g_signal;
}
void reset_stop() {
  g_signal = 0;
}

}  // namespace occ::train
