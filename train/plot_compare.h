#pragma once
// One validation metric of several training runs on one chart (`occflow plot`): a line per
// label, the mean over the runs that share it (the seeds of one configuration) at the
// steps where all of them validated, and the validation set's zero-flow EPE as a level.
#include <cmath>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace occ::train {

struct LabelledRuns {
  std::string label;
  std::vector<std::filesystem::path> logs;  // log.jsonl files
};

// The metrics a validation record may hold (docs/TRAINING.md's log records).
const std::vector<std::string>& validation_metrics();

struct ValidationCurve {
  std::string name;                            // the label, with "(xN)" for N runs
  std::vector<std::pair<double, double>> pts;  // (step, mean over the label's runs)
  double zero_epe = NAN;                       // of the first run's last record that has it
};

// The curves plot_validation draws, a curve a label in the order labels first appear.
std::vector<ValidationCurve> validation_curves(const std::vector<LabelledRuns>& runs,
                                               const std::string& metric);

// Writes the chart to out. Throws std::runtime_error naming the file for an unreadable log
// or one without a record of the metric, an unknown metric, or runs of one label that
// share no validation step.
void plot_validation(const std::vector<LabelledRuns>& runs, const std::string& metric,
                     const std::string& title, const std::filesystem::path& out);

}  // namespace occ::train
