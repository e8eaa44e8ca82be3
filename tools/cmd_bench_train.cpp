// occflow bench train | infer: the median wall time of a whole training step (upload,
// forward, losses, backward, Adam, read-back) or of one inference, after warm-up, with the
// per-segment GPU time from timestamps. Random inputs; measures, asserts nothing.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "base/rng.h"
#include "dist/communicator.h"
#include "engine/runtime/context.h"
#include "net/model.h"
#include "tools/arg_parse.h"
#include "tools/commands.h"
#include "tools/conv_tuning_flag.h"
#include "tools/host_info.h"
#include "train/ranks.h"
#include "train/step_graph.h"

namespace {

struct BenchFlags {
  std::string preset = "lite", size = "128x128", device, json, switches, dispatch_csv, conv_tuning;
  int batch = 4, warmup = 2, repeats = 5, kernels = 0, pipelines = 0, ranks = 1;
  bool by_segment = false, mpi = false;
  bool no_refine = false;  // bench infer: refinement off, the forward direction alone
} b;

struct Timing {
  double median_ms = 0, build_ms = 0, first_ms = 0;
  std::map<std::string, std::vector<double>> segments;
  std::map<std::string, double> flops;  // the nominal arithmetic a segment's ops declare
  std::vector<std::string> order;
};

// Output files are written after the run: refuse a path whose folder does not exist
// before spending minutes on the measurement.
void check_output_path(const std::string& path, const char* flag) {
  if (path.empty()) return;
  const std::filesystem::path dir = std::filesystem::absolute(path).parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    throw std::runtime_error(
        fmt::format("{} {}: folder {} does not exist", flag, path, dir.string()));
}

void parse_size(int& h, int& w) {
  if (!occ::tools::parse_hw(b.size, h, w) || h <= 0 || w <= 0 || h % 64 || w % 64)
    throw std::runtime_error("--size must be HxW, multiples of 64");
}

// The flags both benches share, checked before anything runs.
void check_flags(int& h, int& w) {
  check_output_path(b.json, "--json");
  check_output_path(b.dispatch_csv, "--dispatch-csv");
  parse_size(h, w);
}

occ::train::StageConfig stage_from_switches() {
  occ::train::StageConfig s{"bench", 1, 1e-5f, true, true, true, true, {}};
  std::string sw = b.switches;
  size_t p = 0;
  while (p < sw.size()) {
    size_t c = sw.find(',', p);
    std::string kv = sw.substr(p, c == std::string::npos ? std::string::npos : c - p);
    auto eq = kv.find('=');
    if (eq == std::string::npos) throw std::runtime_error("--switches: NAME=0|1, got " + kv);
    std::string k = kv.substr(0, eq);
    bool v = kv.substr(eq + 1) != "0";
    if (k == "refine")
      s.refine = v;
    else if (k == "bdw")
      s.bdw = v;
    else if (k == "exclude_occlusion")
      s.exclude_occlusion = v;
    else if (k == "inpainting")
      s.inpainting = v;
    else
      throw std::runtime_error("--switches: unknown switch " + k);
    if (c == std::string::npos) break;
    p = c + 1;
  }
  if (s.inpainting && !s.refine) s.inpainting = false;
  return s;
}

// ranks > 1: the segments and memory are rank 0's (its part of the batch); the step's
// arithmetic is every rank's.
void report(const occ::Context& ctx, const Timing& t, const char* what, int h, int w,
            const occ::MemoryReport& mem, int ranks = 1) {
  fmt::print(
      "device: {}\nhost: {}\n{} {} batch {} {}x{}: median {:.1f} ms ({:.3f} steps/s); build {:.0f} "
      "ms ({} pipelines), first run {:.0f} ms\n",
      ctx.info().name, occ::tools::host_cpu(), what, b.preset, b.batch, h, w, t.median_ms,
      1000.0 / t.median_ms, t.build_ms, ctx.pipelines(), t.first_ms);
  constexpr double MiB = 1024.0 * 1024.0;
  fmt::print(
      "memory: activations {:.0f} MiB (planned peak; {:.0f} MiB without reuse), {:.0f} MiB "
      "persistent, parameters {:.1f} MiB\n",
      mem.planned_peak / MiB, mem.planned_naive / MiB, mem.persistent / MiB, mem.parameters / MiB);
  if (ranks > 1)
    fmt::print("the memory above and the segments below are rank 0's (batch {} of {}):\n",
               b.batch / ranks, b.batch);
  // GFLOP: the conv and correlation arithmetic a segment declares (2 per multiply-add);
  // GFLOP/s over the segment's whole time, so small levels show their fixed costs.
  fmt::print("{:<28} {:>10} {:>8} {:>8}\n", "segment", "median ms", "GFLOP", "GFLOP/s");
  nlohmann::json segs = nlohmann::json::array();
  double gflop = 0;
  for (const auto& name : t.order) {
    auto v = t.segments.at(name);
    std::sort(v.begin(), v.end());
    const double m = v[v.size() / 2], gf = t.flops.at(name) * 1e-9;
    gflop += gf;
    if (gf > 0)
      fmt::print("{:<28} {:>10.2f} {:>8.3f} {:>8.1f}\n", name, m, gf, m > 0 ? gf / m * 1e3 : 0.0);
    else
      fmt::print("{:<28} {:>10.2f}\n", name, m);
    segs.push_back({{"name", name}, {"median_ms", m}, {"gflop", gf}});
  }
  const double rank0 = gflop;
  gflop *= ranks;
  fmt::print(
      "arithmetic: {:.2f} GFLOP a run (conv2d, correlation{}), {:.1f} GFLOP/s over the median\n",
      gflop, ranks > 1 ? fmt::format("; {} ranks of {:.2f}", ranks, rank0) : std::string(),
      gflop / t.median_ms * 1e3);
  if (!b.json.empty()) {
    std::ofstream f(b.json);
    if (!f) throw std::runtime_error("cannot write " + b.json);
    f << nlohmann::json{{"device", ctx.info().name},
                        {"host_cpu", occ::tools::host_cpu()},
                        {"preset", b.preset},
                        {"batch", b.batch},
                        {"h", h},
                        {"w", w},
                        {"median_step_ms", t.median_ms},
                        {"pipelines", ctx.pipelines()},
                        {"steps_per_s", 1000.0 / t.median_ms},
                        {"activation_peak_bytes", mem.planned_peak},
                        {"gflop", gflop},
                        {"segments", segs}}
             .dump(2)
      << "\n";
  }
}

// The heaviest kernels of the last run (per-dispatch timestamps), summed by kernel name.
void report_kernels(const std::vector<occ::DispatchTime>& d) {
  if (!b.dispatch_csv.empty()) {
    std::ofstream f(b.dispatch_csv);
    if (!f) throw std::runtime_error("cannot write " + b.dispatch_csv);
    f << "index,segment,kernel,workgroups,ms\n";
    for (size_t i = 0; i < d.size(); ++i)
      f << fmt::format("{},{},{},{},{:.4f}\n", i, d[i].segment, d[i].kernel, d[i].groups, d[i].ms);
    if (!f) throw std::runtime_error("cannot write " + b.dispatch_csv);
    fmt::print("wrote {} dispatches to {}\n", d.size(), b.dispatch_csv);
  }
  if (b.kernels <= 0) return;
  struct Row {
    double ms = 0;
    int n = 0;
  };
  std::map<std::string, Row> by;
  double total = 0;
  for (const auto& x : d) {
    const std::string key = b.by_segment ? x.segment + " | " + x.kernel : x.kernel;
    by[key].ms += x.ms;
    by[key].n++;
    total += x.ms;
  }
  std::vector<std::pair<std::string, Row>> rows(by.begin(), by.end());
  std::sort(rows.begin(), rows.end(),
            [](const auto& a, const auto& c) { return a.second.ms > c.second.ms; });
  fmt::print("\n{} dispatches, {:.1f} ms in all (last run, timed one by one)\n", d.size(), total);
  fmt::print("{:<34} {:>10} {:>8} {:>7}\n", "kernel", "ms", "calls", "share");
  for (int i = 0; i < b.kernels && i < int(rows.size()); ++i)
    fmt::print("{:<34} {:>10.2f} {:>8} {:>6.1f}%\n", rows[i].first, rows[i].second.ms,
               rows[i].second.n, 100.0 * rows[i].second.ms / std::max(total, 1e-9));
}

// The N slowest pipeline builds of the context (vkCreateComputePipelines' own time; they
// run side by side, so the graph build is about their sum over the pool's threads).
void report_pipelines(occ::Context& ctx) {
  if (b.pipelines <= 0) return;
  const auto v = ctx.kernels().build_times();
  double total = 0;
  for (const auto& p : v) total += p.ms;
  fmt::print("\n{} pipelines, {:.0f} ms of builds in all\n", v.size(), total);
  fmt::print("{:<52} {:>10}\n", "pipeline (shader: specialisation constants)", "build ms");
  for (int i = 0; i < b.pipelines && i < int(v.size()); ++i)
    fmt::print("{:<52} {:>10.1f}\n", fmt::format("{}: {}", v[i].name, fmt::join(v[i].spec, " ")),
               v[i].ms);
}

template <class Build, class Step, class Segs>
Timing measure(Build build, Step step, Segs segs) {
  using Clock = std::chrono::steady_clock;
  Timing t;
  auto t0 = Clock::now();
  build();
  auto t1 = Clock::now();
  step();
  auto t2 = Clock::now();
  t.build_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  t.first_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  for (int i = 1; i < b.warmup; ++i) step();
  std::vector<double> ms;
  for (int i = 0; i < std::max(1, b.repeats); ++i) {
    auto a = Clock::now();
    step();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
    for (const auto& s : segs()) {
      if (!t.segments.count(s.name)) {
        t.order.push_back(s.name);
        t.flops[s.name] = s.flops;
      }
      t.segments[s.name].push_back(s.ms);
    }
  }
  std::sort(ms.begin(), ms.end());
  t.median_ms = ms[ms.size() / 2];
  return t;
}

// One rank's bench (the only one without --mpi or --ranks); rank 0 reports.
int bench_train_rank(occ::dist::Communicator& comm, int h, int w) {
  occ::ContextOptions co;
  co.device = occ::train::device_for_rank(b.device, comm);
  co.quiet = !comm.is_root();
  occ::Context ctx(co);
  occ::tools::apply_conv_tuning(ctx, b.conv_tuning);
  occ::train::TrainConfig cfg = occ::train::TrainConfig::demo("/tmp");
  cfg.model = occ::net::ModelConfig::preset_named(b.preset);
  cfg.batch = b.batch;
  cfg.crop_h = h;
  cfg.crop_w = w;
  occ::train::StageConfig stage = stage_from_switches();
  const int rh = h + 2 * cfg.margin, rw = w + 2 * cfg.margin;
  const int n = b.batch / comm.size();
  std::unique_ptr<occ::train::StepGraph> sg;
  occ::data::TrainBatch batch;
  batch.n = n;
  batch.h = h;
  batch.w = w;
  batch.rh = rh;
  batch.rw = rw;
  occ::Rng rng(1 + uint64_t(comm.rank()));
  auto fill = [&](std::vector<float>& v, size_t count) {
    v.resize(count);
    for (auto& x : v) x = float(rng.uniform(0, 1));
  };
  size_t img = size_t(n) * 3 * h * w, raw = size_t(n) * 3 * rh * rw;
  fill(batch.img1, img);
  fill(batch.img2, img);
  fill(batch.raw1, raw);
  fill(batch.raw2, raw);
  batch.crop1 = batch.img1;
  batch.crop2 = batch.img2;
  batch.p0.assign(size_t(2) * n, float(cfg.margin));
  std::vector<double> comm_ms;
  uint64_t comm_bytes = 0;
  Timing t = measure(
      [&] {
        sg = std::make_unique<occ::train::StepGraph>(ctx, cfg, stage, rh, rw, &comm);
        sg->model().initialize(sg->graph(), 1);
      },
      [&] {
        sg->upload(batch);
        occ::train::StepResult r = sg->run(1e-5f);
        comm_ms.push_back(r.comm_ms);
        comm_bytes = r.comm_bytes;
      },
      [&] { return sg->graph().segment_times(); });
  if (!comm.is_root()) return 0;
  report(ctx, t, "train step", h, w, sg->graph().memory_report(), comm.size());
  if (comm.distributed()) {
    // The timed runs are the last `repeats` of comm_ms.
    std::vector<double> v(comm_ms.end() - std::max(1, b.repeats), comm_ms.end());
    std::sort(v.begin(), v.end());
    const double m = v[v.size() / 2];
    fmt::print(
        "ranks {} (batch {} each): collectives median {:.1f} ms a step ({:.0f}% of the step, "
        "waiting included), {:.2f} MB sent a step by rank 0\n",
        comm.size(), n, m, 100.0 * m / t.median_ms, double(comm_bytes) * 1e-6);
  }
  report_kernels(sg->graph().dispatch_times());
  report_pipelines(ctx);
  return 0;
}

int run_bench_train() {
  int h = 0, w = 0;
  check_flags(h, w);
  if (b.mpi && b.ranks > 1) throw std::runtime_error("--ranks and --mpi: choose one");
  // --mpi: every rank of mpirun steps on its part of the batch (the gradients summed);
  // --ranks N: N ranks as threads of this process, the same way.
  std::unique_ptr<occ::dist::Communicator> single = occ::dist::make_single_process();
  occ::dist::Communicator& comm = b.mpi ? occ::dist::world() : *single;
  const int ranks = b.mpi ? comm.size() : b.ranks;
  if (ranks < 1 || b.batch % ranks != 0)
    throw std::runtime_error(
        fmt::format("--batch {} does not split over {} ranks", b.batch, ranks));
  // --kernels, --dispatch-csv: the recorders built from here on time every dispatch (set
  // before the ranks' threads start).
  if (b.kernels > 0 || !b.dispatch_csv.empty()) setenv("OCCFLOW_PROFILE_DISPATCHES", "1", 1);
  if (b.mpi || ranks == 1) {
    if (comm.distributed()) occ::train::share_cores(comm);
    return bench_train_rank(comm, h, w);
  }
  occ::train::run_thread_ranks_on_cores(
      ranks, [&](occ::dist::Communicator& c) { bench_train_rank(c, h, w); });
  return 0;
}

int run_bench_infer() {
  int h = 0, w = 0;
  check_flags(h, w);
  // --kernels, --dispatch-csv: the recorders built from here on time every dispatch.
  if (b.kernels > 0 || !b.dispatch_csv.empty()) setenv("OCCFLOW_PROFILE_DISPATCHES", "1", 1);
  occ::ContextOptions co;
  co.device = b.device;
  occ::Context ctx(co);
  occ::tools::use_inference_tuning(ctx);  // as infer's
  occ::tools::apply_conv_tuning(ctx, b.conv_tuning);
  auto cfg = occ::net::ModelConfig::preset_named(b.preset);
  std::unique_ptr<occ::Graph> g;
  std::vector<float> in(size_t(2) * b.batch * 3 * h * w, 0.5f);
  Timing t = measure(
      [&] {
        g = std::make_unique<occ::Graph>(ctx);
        occ::net::OccInpFlow model(cfg);
        occ::Value images = g->input("images", {2 * b.batch, 3, h, w});
        model.declare(*g);
        // Without refinement, as `occflow infer` of a stage-1 model: V_f alone.
        occ::net::ModelOptions mo;
        mo.refine = !b.no_refine;
        mo.forward_only = b.no_refine;
        auto out = model.forward(*g, images, mo);
        g->keep(out.flow, "flow");
        g->compile();
        model.initialize(*g, 1);
      },
      [&] {
        g->upload("images", in);
        g->run();
        (void)g->read("flow");
      },
      [&] { return g->segment_times(); });
  report(ctx, t, "inference", h, w, g->memory_report());
  report_kernels(g->dispatch_times());
  report_pipelines(ctx);
  return 0;
}

void common(CLI::App* s) {
  s->add_option("--preset", b.preset, "paper | lite")->check(CLI::IsMember({"paper", "lite"}));
  s->add_option("--batch", b.batch, "Image pairs per step");
  s->add_option("--size", b.size, "HxW (multiples of 64)");
  s->add_option("--device", b.device, "Vulkan device index or name substring");
  s->add_option("--conv-tuning", b.conv_tuning, occ::tools::kConvTuningHelp);
  s->add_option("--json", b.json, "Write the result as JSON");
  s->add_option("--warmup", b.warmup, "Untimed runs first (the first compiles the pipelines)");
  s->add_option("--repeats", b.repeats, "Timed runs (median reported)");
  s->add_option("--kernels", b.kernels,
                "Also time every dispatch and list the N heaviest kernels (adds overhead)");
  s->add_flag("--by-segment", b.by_segment, "With --kernels: one row per segment and kernel");
  s->add_option("--pipelines", b.pipelines,
                "Also list the N slowest pipeline builds (where the build time goes)");
  s->add_option(
      "--dispatch-csv", b.dispatch_csv,
      "Time every dispatch and write the last run's as CSV (segment, kernel, workgroups, ms)");
}

occ::tools::Registration reg_train(
    [](CLI::App& app) {
      auto* s = occ::tools::group(app, "bench", "Measure throughput")
                    ->add_subcommand("train", "Median time of a whole training step");
      common(s);
      s->add_option("--switches", b.switches,
                    "refine=1,bdw=1,exclude_occlusion=1,inpainting=1 (default: all on)");
      s->add_flag("--mpi", b.mpi,
                  "Under mpirun: each rank steps on its part of --batch and the gradients are "
                  "summed; reports the collectives' time and bytes");
      s->add_option("--ranks", b.ranks,
                    "N data-parallel ranks as threads of this process, one core each on a CPU "
                    "device (as `occflow train --ranks N`); reports as --mpi does")
          ->check(CLI::Range(1, 256));
      return s;
    },
    run_bench_train);

occ::tools::Registration reg_infer(
    [](CLI::App& app) {
      auto* s =
          occ::tools::group(app, "bench", "Measure throughput")
              ->add_subcommand("infer", "Median time of one inference (both directions, refined)");
      common(s);
      s->add_flag("--no-refine", b.no_refine,
                  "Refinement off and the forward direction alone, as `occflow infer` of a "
                  "model trained without it (the shipped one)");
      return s;
    },
    run_bench_infer);

}  // namespace
