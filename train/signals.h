#pragma once
// SIGINT / SIGTERM set a flag the training loop polls between steps, so the run can write
// a checkpoint and exit cleanly instead of dying mid-step.
namespace occ::train {

void install_stop_handlers();
bool stop_requested();
int stop_signal();  // the signal that asked (0 if none)
void reset_stop();

}  // namespace occ::train
