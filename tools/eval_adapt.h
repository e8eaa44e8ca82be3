#pragma once
// `occflow eval --adapt N[,N...]`: each pair is adapted on itself alone (a fresh copy of the
// model each time, no ground truth), and its flow is taken after each listed step count
// from one adaptation run, so 0,50,200,1000 costs 1,000 steps a pair, not 1,250. The
// seconds of a count are the adaptation's up to it (graph build included) plus its
// prediction.
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "data/types.h"
#include "net/inference.h"
#include "tools/infer_adapt.h"

namespace occ::tools {

class AdaptedFlows {
 public:
  // log: when not empty, a JSON line per adaptation step ({"pair", "step", "loss", "photo",
  // "census", "smooth"}) is written there, for studying the loss curve against the EPE.
  AdaptedFlows(Context& ctx, std::string model_path, std::vector<int> counts, AdaptFlags flags,
               const net::PredictorOptions& po, const std::string& log = "");
  // The flow of `s` after `k` steps (k one of the counts); adapts s on the first request.
  data::FlowField flow(const data::Sample& s, int k);
  double seconds(const std::string& pair, int k) const { return at(pair, k).seconds; }
  int steps_run(const std::string& pair, int k) const { return at(pair, k).steps; }

 private:
  struct Snapshot {
    data::FlowField flow;
    double seconds = 0;
    int steps = 0;
  };
  const Snapshot& at(const std::string& pair, int k) const;
  void adapt(const data::Sample& s);

  Context& ctx_;
  std::string model_;
  std::vector<int> counts_;
  AdaptFlags flags_;
  net::PredictorOptions po_;
  std::map<std::string, std::map<int, Snapshot>> done_;
  std::unique_ptr<std::ofstream> log_;
};

// "0,50,200" -> {0, 50, 200}: sorted, distinct, each 0..1000000. Throws naming the flag.
std::vector<int> parse_adapt_counts(const std::string& s);

}  // namespace occ::tools
