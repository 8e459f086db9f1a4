// radixk-sim --engine model (model_run.hpp).
#include "model_run.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "radixk/models/engine_frame.hpp"
#include "radixk/models/netmodel.hpp"
#include "radixk/rle.hpp"
#include "frame_results.hpp"
#include "run_config.hpp"
#include "sim_limits.hpp"


#ifndef RADIXK_VERSION
#define RADIXK_VERSION "unknown"
#endif

namespace radixk::sim {
namespace {

constexpr const char* kUseSmpi = "; use --engine smpi";

/// radixk-run's options as radixk-sim would give them to smpirun, parsed and checked as
/// radixk-run checks them (for p ranks), plus the model engine's own refusals.
struct ParsedRun {
  FrameOptions opt{true};
  Setup setup;
};

void refuse_unmodelled(const CLI::App& app, const FrameOptions& opt) {
  if (opt.payload != "modeled")
    throw Error("--payload " + opt.payload + ": the model engine composites indices only (--payload modeled)" +
                kUseSmpi + " for real pixels");
  const std::pair<bool, const char*> refused[] = {
      {opt.check, "--check compares real pixels with the serial reference"},
      {!opt.output.empty(), "--output writes the gathered picture, which needs real pixels"},
      {!opt.save_inputs.empty(), "--save-inputs writes real pixels"},
      {!opt.inputs.empty(), "--inputs composites saved pictures (real pixels)"},
      {opt.start == "raster", "--start raster encodes real framebuffers"},
      {!opt.phase_log.empty(), "--phase-log (and --trace) record SMPI's per-rank time line"},
      {app.count("--validate-only") > 0 || app.count("--validate-procs") > 0,
       "--validate-only and --validate-procs are radixk-sim's own check of radixk-run"},
  };
  for (const auto& [given, what] : refused)
    if (given) throw Error(std::string(what) + ": the model engine does not do that" + kUseSmpi);
}

ParsedRun parse_run(const std::vector<std::string>& args, int p) {
  ParsedRun pr;
  CLI::App app{"radixk-sim --engine model: radixk-run's options"};
  add_run_options(app, pr.opt, true);
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes a vector back to front
  try {
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    throw Error(std::string("radixk-run's options: ") + e.what());
  }
  refuse_unmodelled(app, pr.opt);  // first: these say to use --engine smpi
  check_run_options(app, pr.opt, true);
  pr.setup = make_setup(pr.opt, true, p);
  check_outputs(pr.opt);
  validate_workload(pr.opt, pr.setup.size, p);
  return pr;
}

/// The machine's routes as the network model sees them; a topology whose routes are SimGrid's
/// own (fat tree, dragonfly) is refused.
std::unique_ptr<models::NetTopology> make_topology(const ModelRun& run) {
  try {
    return std::make_unique<models::NetTopology>(*run.machine, *run.allocation);
  } catch (const platforms::MachineError& e) {
    throw Error(std::string("machine ") + run.machine->name + ": the model engine cannot route it (" + e.what() +
                ")" + kUseSmpi);
  }
}

// Memory of a model run (peak RSS, /usr/bin/time, this project's 2-core host, 2026-12-22,
// after the modeled payload frees each round's indices as soon as they are read and the engine
// hands every rank's input to its compositor; radixk-sim --engine model --megapixels 64 --lb off
// --quiet; KB; the k lists in brackets):
//   intrepid p = 256 k auto ([128, 2]): 38,664; 512 ([128, 4]): 67,192; 1,024 ([128, 8]): 123,696;
//   1,024 --k 8 ([8, 8, 8, 2]): 28,188; 2,048 --k 8: 45,876; 4,096 --k 8: 80,436; 4,096 k auto
//   ([32, 32, 4]): 170,060; 32,768 k auto ([32, 32, 32]): 1,288,124; jaguar 4,096 k auto
//   ([64, 64]): 268,068; jaguar 32,768 ([8, 8, 8, 8, 8]): 491,348.
// A least-squares reading: 19.4 MiB + 3.8 KiB per rank + 565 B per message in flight (the
// largest k - 1, p times) + 194 B per message a rank sends in the frame. The estimate rounds up:
// 24 MiB for the program, 8 KiB per rank, 640 B per message in flight, 224 B per message, plus
// the input (256 B + 16 B per row of its index): 1.2 to 1.7 times what the runs above took. The
// estimate before these cuts (40 KiB a rank, 1.25 KiB a message in flight, 16 B a message) was
// 1.7 to 2.8 times their peaks now, and refused runs that fit. `--dry-run` prints it.
constexpr std::uint64_t kProgramBytes = 24u << 20;
constexpr std::uint64_t kEngineBytesPerRank = 8 * 1024;
constexpr std::uint64_t kBytesPerMessageInFlight = 640;
constexpr std::uint64_t kBytesPerMessage = 224;
constexpr std::uint64_t kInputBytesPerRank = 256, kInputBytesPerRow = 16;
// Balancing gathers every rank's boxes (4 int64 each, the allgatherv's result); the model engine
// gives every rank one copy (ModelTransport::allgatherv_shared) and the compositor memoizes the
// partitions in it, so it is counted once, not per rank (before 2026-12-22 it was per rank: p^2
// boxes). 80 B a box rounds up the copy (32 B), the block unions and partitions made from it.
// Balancing's redistribution adds up to k - 1 messages a round but the last (counted as messages).
// Measured (peak RSS, 2026-12-22, with the cuts above): jaguar, 32 MP, k auto, --lb on / --lb
// off: 29 / 25 MiB at p = 1,024, 274 / 256 MiB at 4,096, 751 / 494 MiB at 8,192; estimated 0.06 /
// 0.05, 0.55 / 0.34 and 1.17 / 0.65 GiB. Also within the estimate: intrepid 1,024 16 MP volume
// (110 MiB, 0.15 GiB), jaguar 512 8 MP volume zoom 1.5 (22 MiB, 0.05), lens 8 (8 MiB, 0.02),
// jaguar 32,768 4 MP k 4 (351 MiB, 0.53).
constexpr std::uint64_t kBytesPerGatheredBox = 80;

/// Rows of nonempty pixels of one rank (what its index costs): synthetic, its boxes' rows; volume,
/// the projection of a kd block (about 1 / cbrt(p) of the volume per axis, at most sqrt(3) of that
/// on the screen, times the zoom: 1 fits the volume's bounding sphere to the image).
std::int64_t rows_per_rank(const FrameOptions& opt, const ImageSize& size, int p) {
  if (opt.workload == "volume") {
    const double share = std::min(1.0, std::sqrt(3.0) * opt.zoom / std::cbrt(static_cast<double>(p)));
    return static_cast<std::int64_t>(std::ceil(share * static_cast<double>(size.height)));
  }
  const models::SyntheticParams sp = synthetic_params(opt, size, p);
  const double area = static_cast<double>(models::nonempty_area(sp)) / std::max(1, opt.boxes_per_rank);
  const double h = std::sqrt(area * static_cast<double>(size.height) / static_cast<double>(size.width));
  return opt.boxes_per_rank * std::min<std::int64_t>(size.height, static_cast<std::int64_t>(std::ceil(h)) + 1);
}

std::uint64_t check_memory(const ModelRun& run, const ParsedRun& pr, int p) {
  const Schedule s = make_schedule(pr.setup.cfg, p, pr.setup.size);
  const bool may_balance = pr.setup.cfg.may_balance(p);
  std::int64_t messages = 1, in_flight = 1;  // the fold's
  for (int r = 0; r < s.rounds(); ++r) {
    const std::int64_t m = (s.k(r) - 1) * (may_balance && r + 1 < s.rounds() ? 2 : 1);  // + the redistribution's
    messages += m;
    in_flight = std::max(in_flight, m);
  }
  const std::int64_t gathered = may_balance ? static_cast<std::int64_t>(p) * std::max(1, pr.opt.boxes_per_rank) : 0;
  const std::uint64_t need =
      model_memory_estimate(p, rows_per_rank(pr.opt, pr.setup.size, p), messages, in_flight, gathered);
  const double need_gib = static_cast<double>(need) / (1024.0 * 1024.0 * 1024.0);
  const double avail = mem_available_gib();
  if (run.limit_check && avail > 0 && need_gib > avail) {
    char why[160] = "";
    if (gathered > 0)
      std::snprintf(why, sizeof why, ", and %.0f MiB for balancing's gathered boxes",
                    static_cast<double>(kBytesPerGatheredBox) * static_cast<double>(gathered) / 1048576.0);
    char msg[600];
    std::snprintf(msg, sizeof msg,
                  "--procs %d: the model engine would need about %.1f GiB (estimate: %.0f KiB per rank%s), %.1f GiB "
                  "are available; use fewer ranks or a smaller image%s (--no-limit-check to try anyway)",
                  p, need_gib, static_cast<double>(need) / 1024.0 / p, why, avail, gathered > 0 ? ", or --lb off" : "");
    throw Error(msg);
  }
  return need;
}

/// Every rank's input in this process, made as radixk-run's modeled payload makes its own.
template <class F>
struct ModelInputs {
  std::vector<EncodedImage<F>> images;
  std::vector<std::vector<Box>> boxes;
  std::unique_ptr<VolumeWorld> volume;  // the scene, camera and kd tree, built once
  VisibilityOrder order = VisibilityOrder::identity(1);
};

template <class F>
void make_inputs(const FrameOptions& opt, const ImageSize& size, int p, ModelInputs<F>& in) {
  const std::size_t n = static_cast<std::size_t>(p);
  in.images.resize(n);
  in.boxes.assign(n, {});
  if (opt.workload == "volume") {
    models::VolumeOptions vo = opt.volume;
    const std::string range = measured_range_text(vo, size);
    if (!range.empty()) vo.range_text = range;
    in.volume = std::make_unique<VolumeWorld>(vo, size, false, p);
    in.order = in.volume->kd.order(in.volume->camera);  // O(log p) lookups, no p-sized list
    for (int r = 0; r < p; ++r) {
      models::VolumeGrid data;
      const models::RowSpans fp = volume_footprint(*in.volume, in.volume->kd.block(r), opt.footprint_brick, true, data);
      if (!fp.box.empty()) in.boxes[static_cast<std::size_t>(r)].push_back(fp.box);
      encode_index_only_spans(size, fp.box.y0, fp.row_start, fp.spans, in.images[static_cast<std::size_t>(r)]);
      in.images[static_cast<std::size_t>(r)].runs_mut().shrink_to_fit();  // kept all frame, p of them
    }
    return;
  }
  const models::SyntheticParams sp = synthetic_params(opt, size, p);
  models::validate(sp);
  in.order = VisibilityOrder::from_name(opt.order, p, opt.seed);
  for (int r = 0; r < p; ++r) {
    in.boxes[static_cast<std::size_t>(r)] = models::boxes_for_rank(sp, r);
    encode_index_only(size, in.boxes[static_cast<std::size_t>(r)], in.images[static_cast<std::size_t>(r)]);
    in.images[static_cast<std::size_t>(r)].runs_mut().shrink_to_fit();  // kept all frame, p of them
  }
}

template <class F>
int run_frames(const ParsedRun& pr, models::NetTopology& topo, int p, const std::string& stats_path,
               double resolve_fraction) {
  models::EngineOptions eo;
  if (resolve_fraction >= 0) eo.net.resolve_fraction = resolve_fraction;
  const FrameOptions& opt = pr.opt;
  const ImageSize& size = pr.setup.size;
  ModelInputs<F> in;
  make_inputs(opt, size, p, in);
  // radixk-run charges each rank its encode before the frame's barrier: rank 0's is its
  // generate_rank0_s (simulated), outside total_s.
  const double gen_s =
      pr.setup.charging ? pr.setup.cfg.costs.encode_seconds(static_cast<double>(union_area(in.boxes.front()))) : 0.0;
  int failures = 0;
  nlohmann::json runs = nlohmann::json::array(), warmups = nlohmann::json::array(), counters = nlohmann::json::array();
  for (int frame = 0; frame < opt.warmup + opt.repeat; ++frame) {
    const bool warm = frame < opt.warmup;
    const int rep = warm ? frame : frame - opt.warmup;
    models::FrameReport report;
    // The last frame consumes the inputs (each rank's index is freed once cut: 2 KiB a rank at
    // jaguar 32,768, 64 MP); earlier ones composite the same inputs again.
    const bool last = frame + 1 == opt.warmup + opt.repeat;
    const auto stats = last ? models::simulate_frame<F>(topo, std::move(in.images), in.boxes, in.order, pr.setup.cfg,
                                                        eo, &report)
                            : models::simulate_frame<F>(topo, in.images, in.boxes, in.order, pr.setup.cfg, eo, &report);
    const Aggregate a = aggregate_ranks(stats, 0.0);
    std::vector<std::pair<unsigned long long, unsigned long long>> pieces;
    pieces.reserve(stats.size());
    for (const auto& st : stats) pieces.emplace_back(st.final_piece.begin, st.final_piece.end);
    const bool owned = stats.size() == static_cast<std::size_t>(p) && ranges_tile(pieces, size.pixels());
    nlohmann::json r = frame_record(opt, pr.setup.cfg, pr.setup.table, size, p, F::name, rep, warm, a,
                                    stats.front().ks, nullptr, gen_s, false, "model",
                                    in.volume ? &in.volume->scene : nullptr);
    if (resolve_fraction >= 0) r["model_resolve_fraction"] = resolve_fraction;
    // The engine's own counters (what the frame cost to simulate, not what it costs).
    const auto& es = report.engine;
    counters.push_back({{"frame", frame},
                         {"warmup", warm},
                         {"flows", es.flows},
                         {"resumes", es.resumes},
                         {"collectives", es.collectives},
                         {"max_requests", es.max_requests},
                         {"net_solves", es.net.solves},
                         {"net_solved_flows", es.net.solved_flows},
                         {"net_local_solves", es.net.local_solves},
                         {"net_solved_flow_entries", es.net.solved_flow_entries},
                         {"net_event_batches", es.net.event_batches},
                         {"net_stalled_starts", es.net.stalled_starts}});
    if (!file_record(r, check_invariants(a, owned, "radixk-sim"), warm, opt.quiet, warmups, runs)) ++failures;
    if (!opt.json_file.empty()) write_run_json(opt.json_file, "radixk-sim", RADIXK_VERSION, warmups, runs);
    if (!stats_path.empty())
      write_text_atomically(stats_path, nlohmann::json({{"engine", "model"}, {"frames", counters}}).dump(1) + "\n",
                            "engine statistics");
  }
  if (!opt.quiet && opt.repeat > 1) print_medians(runs);
  return failures ? 3 : 0;
}

}  // namespace

std::uint64_t model_memory_estimate(std::int64_t p, std::int64_t index_rows, std::int64_t messages_per_rank,
                                    std::int64_t concurrent_per_rank, std::int64_t gathered_boxes) {
  const std::uint64_t input =
      kInputBytesPerRank + kInputBytesPerRow * static_cast<std::uint64_t>(std::max<std::int64_t>(index_rows, 0) + 1);
  const std::uint64_t per_rank =
      kEngineBytesPerRank + input +
      kBytesPerMessageInFlight * static_cast<std::uint64_t>(std::max<std::int64_t>(concurrent_per_rank, 0)) +
      kBytesPerMessage * static_cast<std::uint64_t>(std::max<std::int64_t>(messages_per_rank, 0));
  return kProgramBytes + static_cast<std::uint64_t>(std::max<std::int64_t>(p, 0)) * per_rank +
         kBytesPerGatheredBox * static_cast<std::uint64_t>(std::max<std::int64_t>(gathered_boxes, 0));
}

std::uint64_t validate_model_run(const ModelRun& run, const std::vector<std::string>& args) {
  const int p = run.allocation->procs;
  const ParsedRun pr = parse_run(args, p);
  (void)make_topology(run);
  return check_memory(run, pr, p);
}

int run_model(const ModelRun& run, const std::vector<std::string>& args) {
  const int p = run.allocation->procs;
  const ParsedRun pr = parse_run(args, p);
  const std::unique_ptr<models::NetTopology> topo = make_topology(run);
  check_memory(run, pr, p);
  if (pr.setup.format == "rgba32f") return run_frames<RGBA32F>(pr, *topo, p, run.stats_path, run.resolve_fraction);
  if (pr.setup.format == "rgba8") return run_frames<RGBA8>(pr, *topo, p, run.stats_path, run.resolve_fraction);
  return run_frames<RGBAZ32F>(pr, *topo, p, run.stats_path, run.resolve_fraction);
}

}  // namespace radixk::sim
