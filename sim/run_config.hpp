// radixk-run's options, the checks they get before any work, the compositing
// configuration built from them and the workload set-up that does not need
// MPI: shared by radixk-run (every MPI flavour) and radixk-sim's model engine
// (sim/model_run.cpp), which parses the same options for all p ranks in one
// process. Header-only, no MPI.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "radixk/config.hpp"
#include "radixk/imageio.hpp"
#include "radixk/interlace.hpp"
#include "radixk/ktable_json.hpp"
#include "radixk/models/camera.hpp"
#include "radixk/models/footprint.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/synthetic.hpp"
#include "radixk/models/volume_cli.hpp"
#include "radixk/schedule.hpp"
#include "radixk/visibility_order.hpp"
#include "frame_results.hpp"
#include "output_check.hpp"

namespace radixk::sim {

/// radixk-run's options (add_run_options defines them).
struct FrameOptions {
  std::int64_t width = 0, height = 0;
  double megapixels = 0;
  std::string workload = "synthetic";
  double zoom = 1.0;
  std::uint64_t seed = 1;
  int boxes_per_rank = 1;
  double empty_fraction = 0;
  std::string algorithm = "radixk";
  std::string k = "8";
  std::string machine;
  std::string ktable_file;
  std::string lb = "off";
  double lb_threshold = -1;
  int repeat = 1;
  std::string order = "rank";
  std::string format = "rgba32f";
  std::string payload = "real";
  std::string receive = "worst-case";
  std::string interlace = "none";
  std::string save_inputs;
  std::string inputs;  // --inputs DIR: composite saved inputs
  std::string save_compression = "zip";  // --save-compression
  // Where a frame's timer starts: "raster" (a framebuffer, encoding timed)
  // or "encoded". Default: raster under mpirun (what a renderer and IceT
  // see); encoded under SMPI, where the simulator's studies, golden timings
  // and a full-frame raster per rank in one address space would not fit.
  std::string start;
  int warmup = 0;  // frames run first and reported apart
  int wait_sleep_us = 0;       // --wait-sleep-us
  std::string output;
  std::string json_file;
  std::string costs_file;
  std::string phase_log;
  bool check = false;
  bool quiet = false;
  bool validate_only = false;  // --validate-only: check the options (as for --validate-procs ranks), run nothing
  int validate_procs = 0;
  models::VolumeOptions volume;  // --workload volume (zoom and seed copied from above)
  int footprint_brick = models::kFootprintBrick;  // --workload volume: 0 = the block's convex hull
  /// `simulated`: the defaults of a simulated run (SMPI or the model engine), else of mpirun.
  explicit FrameOptions(bool simulated) : start(simulated ? "encoded" : "raster"), warmup(simulated ? 0 : 1) {}
};

/// radixk-run's command line: every option of FrameOptions. `simulated` selects the defaults
/// and help of a simulated run (SMPI or the model engine).
inline void add_run_options(CLI::App& app, FrameOptions& opt, bool simulated) {
  app.add_option("--width", opt.width, "image width in pixels");
  app.add_option("--height", opt.height, "image height in pixels");
  app.add_option("--megapixels", opt.megapixels, "square image of this many MP (1 MP = 2^20 pixels), instead of --width/--height");
  app.add_option("--workload", opt.workload,
                 "workload: synthetic (checkerboards) or volume (rank r ray-casts kd block r of a volume; "
                 "visibility order from the kd tree)")
      ->check(CLI::IsMember({"synthetic", "volume"}));
  app.add_option("--zoom", opt.zoom,
                 "zoom: synthetic, scales each rank's nonempty area; volume, scales the projected volume (1 fits "
                 "its bounding sphere to the image; the paper's middle level 1.5, ours 1.0, 1.5, 2.0) (default 1)");
  app.add_option("--seed", opt.seed, "seed of the workload (volume: of the procedural field) and of a random order")
      ->check(sim::whole_number_validator());
  app.add_option("--boxes-per-rank", opt.boxes_per_rank, "bounding boxes per rank (default 1)");
  app.add_option("--empty-fraction", opt.empty_fraction, "share of ranks with no nonempty pixels (default 0)");
  app.add_option("--algorithm", opt.algorithm, "radixk, binary-swap or direct-send");
  app.add_option("--k", opt.k, "auto (the machine's table), a target k, or a list like 8,8,4");
  app.add_option("--machine", opt.machine, "machine whose target-k table and L threshold to use (intrepid, jaguar, eureka, lens)");
  app.add_option("--ktable", opt.ktable_file, "target-k table file (JSON) instead of the built-in tables");
  app.add_option("--lb", opt.lb, "load balancing: auto, on or off");
  app.add_option("--lb-threshold", opt.lb_threshold, "L threshold for --lb auto (default: the machine's, else 0.5)");
  app.add_option("--repeat", opt.repeat, "frames to composite (default 1)");
  app.add_option("--order", opt.order, "visibility order: rank, reverse or random");
  app.add_option("--format", opt.format, "pixel format: rgba32f, rgba8 or rgbaz32f");
  app.add_option("--payload", opt.payload, "real (pixels composited) or modeled (indices only)");
  app.add_option("--receive", opt.receive, "receive buffers: worst-case, or bounded:BYTES");
  app.add_option("--interlace", opt.interlace,
                 "none, or rows:B: permute blocks of B rows over the frame before compositing (each rank's work "
                 "then comes from all over the image) and restore the real order after the rounds (one more "
                 "exchange); needs --lb off");
  app.add_option("--save-inputs", opt.save_inputs,
                 "write each rank's input (OpenEXR, one file per rank) and inputs.json (size, format, pixel "
                 "conventions, boxes, order, p, and the generator's options) into this folder");
  app.add_option("--save-compression", opt.save_compression,
                 "OpenEXR compression of --save-inputs: zip (default, small) or none (large, read much faster: "
                 "for benchmarks that load the folder many times)")
      ->check(CLI::IsMember({"zip", "none"}));
  app.add_option("--inputs", opt.inputs,
                 "composite the inputs a --save-inputs folder holds (each rank reads its own file; size, format, "
                 "boxes and order come from its inputs.json; p must match)");
  app.add_option("--start", opt.start,
                 std::string("where a frame's timer starts: raster (each rank's framebuffer; encoding is timed, as a "
                             "renderer and IceT see it) or encoded (already run-length encoded). Default ") +
                     (simulated ? "encoded in this SMPI build: the simulator's studies and golden timings start from "
                              "encoded images, and a full-frame raster per rank in one address space would not fit "
                              "at large p"
                            : "raster: what a renderer hands over and what IceT times (docs/vs-icet.md)"))
      ->check(CLI::IsMember({"raster", "encoded"}));
  app.add_option("--warmup", opt.warmup,
                 std::string("frames composited before the --repeat ones (buffers grow, pages are touched); "
                             "reported apart, never in the medians (default ") +
                     (simulated ? "0 in this SMPI build)" : "1)"))
      ->check(CLI::Range(0, 1000000));
  app.add_option("--wait-sleep-us", opt.wait_sleep_us,
                 "0 (default): wait for messages in MPI_Waitany (Open MPI polls there); US > 0: poll with "
                 "MPI_Testany and sleep US microseconds in between, leaving the CPU to ranks with work when there "
                 "are more ranks than cores (mpirun only; see docs/vs-icet.md)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--output", opt.output, "write the gathered composite (.exr or .png)");
  app.add_option("--json", opt.json_file,
                 "write the results: NAME.json holds one JSON document (warm-up frames, every repetition, medians); "
                 "NAME.jsonl one JSON object per line, one per repetition (JSON Lines)");
  app.add_option("--costs", opt.costs_file,
                 "JSON of per-kernel seconds to charge (SMPI build: per_blend, per_copy, per_step, per_encode, "
                 "per_byte, per_message); radixk-sim writes it from a calibration and the machine");
  app.add_option("--phase-log", opt.phase_log,
                 "write every rank's phase intervals (CSV: repetition,rank,phase,round,start_s,end_s) for timelines");
  app.add_flag("--check", opt.check, "compare the gathered image with the serial reference composite");
  app.add_flag("--quiet", opt.quiet, "no summary on the terminal");
  app.add_flag("--validate-only", opt.validate_only,
               "check the options and outputs, run nothing (radixk-sim runs this before the simulation)");
  app.add_option("--validate-procs", opt.validate_procs, "with --validate-only: check for this many ranks");
  auto* vg = app.add_option_group("volume", "--workload volume: data, transfer function, camera");
  models::add_volume_options(*vg, opt.volume, false, "--volume", "--raw-dims", "--raw-type");
  vg->add_option("--footprint-brick", opt.footprint_brick,
                 "sub-brick edge (voxels) of the footprint that sets each rank's box and the modeled payload's "
                 "spans: the hulls of the sub-bricks the transfer function may make visible; 0 = the whole "
                 "block's convex hull")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

/// The synthetic generator's parameters of this run's options for p ranks.
inline models::SyntheticParams synthetic_params(const FrameOptions& opt, const ImageSize& size, int p) {
  models::SyntheticParams sp;
  sp.size = size;
  sp.p = p;
  sp.seed = opt.seed;
  sp.zoom = opt.zoom;
  sp.boxes_per_rank = opt.boxes_per_rank;
  sp.empty_fraction = opt.empty_fraction;
  return sp;
}

inline std::string number_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// Values the option parser accepts but a run cannot use: refused by name,
// with the fix, before any work (identically on every rank).
inline void check_option_values(const CLI::App& app, const FrameOptions& opt) {
  auto given = [&](const char* name) { return app.count(name) > 0; };
  if (given("--megapixels") && !(std::isfinite(opt.megapixels) && opt.megapixels > 0))
    throw Error("--megapixels " + number_text(opt.megapixels) +
                ": the image needs more than 0 megapixels (e.g. --megapixels 4), or give --width and --height");
  if (given("--width") && opt.width < 1)
    throw Error("--width " + std::to_string(opt.width) + ": the image needs at least 1 pixel across");
  if (given("--height") && opt.height < 1)
    throw Error("--height " + std::to_string(opt.height) + ": the image needs at least 1 pixel down");
  if (given("--lb-threshold") && !(std::isfinite(opt.lb_threshold) && opt.lb_threshold > 0 && opt.lb_threshold <= 1))
    throw Error("--lb-threshold " + number_text(opt.lb_threshold) +
                ": the L threshold of --lb auto must be a number with 0 < L <= 1 (e.g. 0.5); omit it for the "
                "machine's");
  if (given("--k") && opt.algorithm == "binary-swap" && opt.k != "2")
    throw Error("--k " + opt.k + " with --algorithm binary-swap: binary swap always uses k = 2; drop --k, or use "
                "--algorithm radixk --k " + opt.k);
  if (given("--k") && opt.algorithm == "direct-send")
    throw Error("--k " + opt.k + " with --algorithm direct-send: direct-send is one round with k = p; drop --k, or "
                "use --algorithm radixk --k " + opt.k);
  sim::check_input_file(opt.ktable_file, "--ktable");
  sim::check_input_file(opt.costs_file, "--costs");
  if (opt.validate_procs < 0 || (given("--validate-procs") && !opt.validate_only))
    throw Error("--validate-procs " + std::to_string(opt.validate_procs) +
                ": give a number of ranks >= 1, together with --validate-only");
}

// Rank 0 writes the outputs: it checks now that it can, and all ranks learn the verdict.
inline void check_outputs(const FrameOptions& opt) {
  namespace fs = std::filesystem;
  const std::pair<const char*, const std::string*> outs[] = {
      {"--json", &opt.json_file}, {"--phase-log", &opt.phase_log}, {"--output", &opt.output}};
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = i + 1; j < 3; ++j) {
      if (outs[i].second->empty() || outs[j].second->empty()) continue;
      std::error_code ec_i, ec_j;  // compare only paths that resolved (two failures are not one path)
      // absolute() first: weakly_canonical leaves a relative path whose first part does not exist
      // unresolved ("x.json" stays "x.json" while "./x.json" becomes "/cwd/x.json")
      const fs::path ci = fs::weakly_canonical(fs::absolute(*outs[i].second), ec_i),
                     cj = fs::weakly_canonical(fs::absolute(*outs[j].second), ec_j);
      if (ec_i || ec_j ? *outs[i].second == *outs[j].second : ci == cj)
        throw Error(std::string(outs[i].first) + " and " + outs[j].first + " both write '" + *outs[i].second +
                    "': one would overwrite the other; give each its own file");
    }
  sim::check_output_file(opt.json_file, "--json");
  sim::check_output_file(opt.phase_log, "--phase-log");
  sim::check_output_file(opt.output, "--output");
  sim::check_output_folder(opt.save_inputs, "--save-inputs");
}

// --validate-only: what run() checks before its work, for `procs` ranks.
inline void validate_workload(const FrameOptions& opt, const ImageSize& size, int procs) {
  if (opt.workload == "volume") {
    const models::VolumeScene s = models::make_volume_scene(opt.volume, size, false);
    (void)models::KdPartition(s.dims, procs);
    return;
  }
  models::SyntheticParams sp = synthetic_params(opt, size, procs);
  models::validate(sp);
  (void)VisibilityOrder::from_name(opt.order, procs, opt.seed);
}

/// The checks main() makes once the options are parsed, before any work (identically on every
/// rank): the values, the volume workload's exclusions, the results file's name and what a
/// simulated run (SMPI, the model engine) cannot do. Copies zoom and seed into the volume options.
inline void check_run_options(const CLI::App& app, FrameOptions& opt, bool simulated) {
  check_option_values(app, opt);
  if (opt.workload == "volume") {
    opt.volume.zoom = opt.zoom;
    opt.volume.seed = opt.seed;
    if (opt.boxes_per_rank != 1 || opt.empty_fraction != 0 || app.count("--order") > 0)
      throw Error("--workload volume: boxes, empty ranks and the order come from the kd blocks and the view; "
                  "drop --boxes-per-rank, --empty-fraction and --order");
    if (!opt.save_inputs.empty()) throw Error("--save-inputs is for the synthetic workload");
    if (!opt.inputs.empty()) throw Error("--inputs is a workload of its own: drop --workload volume");
    if (opt.payload != "modeled" && opt.format != "rgba32f")
      throw Error("--workload volume renders rgba32f pixels: use --format rgba32f, or --payload modeled");
  }
  check_json_name(opt.json_file);
  if (simulated && opt.wait_sleep_us > 0)
    throw Error("--wait-sleep-us sleeps in real time, which SMPI does not simulate: drop it under smpirun");
  if (opt.start == "raster" && opt.payload == "modeled")
    throw Error("--start raster needs real pixels: use --payload real, or --start encoded");
}

struct Setup {
  ImageSize size;
  ComposeConfig cfg;
  std::string format;
  std::shared_ptr<std::vector<KTable>> tables;  // owns what cfg.table points into
  const KTable* table = nullptr;
  bool charging = false;  // compute costs given: charge them (SMPI build)
};

/// The memory part of --costs: {"blend_bytes", "copy_bytes", "encode_bytes", "serialize_bytes",
/// "caches": [{"bytes", "bandwidth"}, ...] smallest first, "memory_bandwidth", "ranks_on_node"}.
inline void read_memory_costs(const std::string& path, const nlohmann::json& j, MemoryCosts& m) {
  auto bad = [&](const std::string& what) { throw Error("--costs '" + path + "': memory: " + what); };
  if (!j.is_object()) bad("expected an object");
  auto number = [&](const nlohmann::json& v, const std::string& key) {
    if (!v.is_number() || v.get<double>() < 0) bad(key + " must be a number >= 0");
    return v.get<double>();
  };
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    if (k == "blend_bytes") m.blend_bytes = number(it.value(), k);
    else if (k == "copy_bytes") m.copy_bytes = number(it.value(), k);
    else if (k == "encode_bytes") m.encode_bytes = number(it.value(), k);
    else if (k == "serialize_bytes") m.serialize_bytes = number(it.value(), k);
    else if (k == "memory_bandwidth") m.memory_bandwidth = number(it.value(), k);
    else if (k == "ranks_on_node") number(it.value(), k);  // recorded for the reader
    else if (k == "caches") {
      if (!it.value().is_array() || it.value().size() > static_cast<std::size_t>(MemoryCosts::kMaxCaches))
        bad("caches must be an array of at most " + std::to_string(MemoryCosts::kMaxCaches) + " {bytes, bandwidth}");
      for (std::size_t i = 0; i < it.value().size(); ++i) {
        const auto& e = it.value()[i];
        if (!e.is_object() || !e.contains("bytes") || !e.contains("bandwidth")) bad("caches[" + std::to_string(i) + "] needs bytes and bandwidth");
        m.cache[i].bytes = number(e["bytes"], "caches bytes");
        m.cache[i].bandwidth = number(e["bandwidth"], "caches bandwidth");
      }
    } else {
      bad("unknown field '" + k + "'");
    }
  }
}

/// Per-kernel costs from a JSON object {"per_blend": s, ...}; every field
/// optional (0), none negative, unknown fields rejected.
inline ComputeCosts load_costs(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error("--costs '" + path + "': cannot open it");
  nlohmann::json j;
  try {
    f >> j;
  } catch (const std::exception& e) {
    throw Error("--costs '" + path + "': not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) throw Error("--costs '" + path + "': expected a JSON object of per-kernel seconds");
  ComputeCosts c;
  const std::pair<const char*, double*> fields[] = {{"per_blend", &c.per_blend},   {"per_copy", &c.per_copy},
                                                    {"per_step", &c.per_step},     {"per_encode", &c.per_encode},
                                                    {"per_byte", &c.per_byte},     {"per_message", &c.per_message}};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const auto& fd : fields)
      if (it.key() == fd.first) {
        known = true;
        if (!it.value().is_number() || it.value().get<double>() < 0)
          throw Error("--costs '" + path + "': " + it.key() + " must be a number of seconds >= 0");
        *fd.second = it.value().get<double>();
      }
    if (it.key() == "memory") {
      known = true;
      read_memory_costs(path, it.value(), c.memory);
    }
    if (!known && it.key().rfind("_", 0) != 0 && it.key() != "source" && it.key() != "machine" && it.key() != "format")
      throw Error("--costs '" + path + "': unknown field '" + it.key() +
                  "' (known: per_blend, per_copy, per_step, per_encode, per_byte, per_message, memory)");
  }
  return c;
}

inline void require_writable_parent(const std::string& path, const char* what) {
  if (path.empty()) return;
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(path).parent_path().empty() ? fs::path(".") : fs::path(path).parent_path();
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw Error(std::string(what) + " '" + path + "': directory '" + dir.string() + "' does not exist; create it first");
}

/// Validates every option before any work (identically on every rank).
inline Setup make_setup(std::int64_t width, std::int64_t height, double megapixels, const std::string& algorithm,
                        const std::string& k, const std::string& machine, const std::string& ktable_file,
                        const std::string& lb, double lb_threshold, const std::string& payload,
                        const std::string& receive, int repeat, const std::string& order, const std::string& format,
                        const std::string& output, const std::string& json_file, const std::string& save_inputs,
                        bool check, const std::string& costs_file, bool smpi, int p) {
  Setup s;
  if (megapixels != 0 && (width != 0 || height != 0))
    throw Error("give either --megapixels or --width and --height, not both");
  if (megapixels != 0) {
    s.size = models::square_megapixels(megapixels);
  } else {
    if (width == 0 && height == 0) {
      width = 512;
      height = 512;
    }
    s.size = {width, height};
    validate(s.size);
  }
  s.cfg.algorithm = parse_algorithm(algorithm);
  s.cfg.k = KSpec::parse(k);
  s.cfg.balance = parse_balance(lb);
  if (!machine.empty() || !ktable_file.empty()) {
    s.tables = std::make_shared<std::vector<KTable>>(ktable_file.empty() ? builtin_ktables()
                                                                         : load_ktables_json_file(ktable_file));
    if (!machine.empty()) {
      s.table = &find_table(*s.tables, machine);
    } else if (s.tables->size() == 1) {
      s.table = &s.tables->front();
    } else {
      throw Error("--ktable " + ktable_file + " holds several tables: choose one with --machine");
    }
  }
  s.cfg.table = s.table;
  s.cfg.lb_threshold = lb_threshold;  // negative (the default): the table's, else 0.5
  if (payload == "real") s.cfg.payload = PayloadWork::pixels;
  else if (payload == "modeled") s.cfg.payload = PayloadWork::index_only;
  else throw Error("unknown payload '" + payload + "': use real or modeled");
  if (receive == "worst-case") {
    s.cfg.receive.kind = ReceivePolicy::Kind::worst_case;
  } else if (receive.rfind("bounded:", 0) == 0) {
    s.cfg.receive.kind = ReceivePolicy::Kind::bounded;
    const std::string bytes = receive.substr(8);
    // Digits only: std::stoull would take "-5" as 2^64 - 5.
    if (bytes.empty() || bytes.size() > 19 || bytes.find_first_not_of("0123456789") != std::string::npos ||
        std::stoull(bytes) == 0)
      throw Error("bad --receive '" + receive + "': BYTES must be a whole number of bytes >= 1; use worst-case or "
                  "bounded:BYTES (e.g. bounded:65536)");
    s.cfg.receive.max_bytes = std::stoull(bytes);
  } else {
    throw Error("bad --receive '" + receive + "': use worst-case or bounded:BYTES (e.g. bounded:65536)");
  }
  if (repeat < 1) throw Error("--repeat " + std::to_string(repeat) + " must be at least 1");
  (void)VisibilityOrder::from_name(order, p, 1);
  if (format != "rgba32f" && format != "rgba8" && format != "rgbaz32f")
    throw Error("unknown format '" + format + "': use rgba32f, rgba8 or rgbaz32f");
  s.format = format;
  if (!output.empty()) {
    const auto ext = std::filesystem::path(output).extension().string();
    if (ext != ".exr" && ext != ".png") throw Error("--output '" + output + "' must end in .exr or .png");
    require_writable_parent(output, "--output");
    check_writable(output);
  }
  require_writable_parent(json_file, "--json");
  if (!save_inputs.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(save_inputs, ec);
    if (ec) throw Error("--save-inputs '" + save_inputs + "': cannot create it (" + ec.message() + ")");
  }
  if (s.cfg.payload == PayloadWork::index_only) {
    if (!smpi) throw Error("--payload modeled runs under SMPI only (libradixk-run-smpi.so with smpirun, or radixk-sim)");
    if (!output.empty()) throw Error("--output needs real pixels: use --payload real");
    if (check) throw Error("--check needs real pixels: use --payload real");
    if (!save_inputs.empty()) throw Error("--save-inputs needs real pixels: use --payload real");
  }
  if (!costs_file.empty()) {
    if (!smpi)
      throw Error("--costs charges simulated compute time: it needs the SMPI build (under mpirun, time is measured)");
    s.cfg.costs = load_costs(costs_file);
    s.charging = true;
  }
  s.cfg.validate();
  if (s.cfg.algorithm == Algorithm::radixk && s.cfg.k.kind == KSpec::Kind::target && s.cfg.k.target > p && p > 1)
    throw Error("--k " + std::to_string(s.cfg.k.target) + " is larger than the " + std::to_string(p) +
                " ranks: give k <= p (k = p is direct-send), or --k auto");
  // An explicit k list must factor p: check now, before any work.
  (void)make_schedule(s.cfg, p, s.size);
  return s;
}

/// make_setup for these options and p ranks, with --interlace parsed and checked.
inline Setup make_setup(const FrameOptions& opt, bool simulated, int p) {
  Setup setup = make_setup(opt.width, opt.height, opt.megapixels, opt.algorithm, opt.k, opt.machine,
                           opt.ktable_file, opt.lb, opt.lb_threshold, opt.payload, opt.receive, opt.repeat, opt.order,
                           opt.format, opt.output, opt.json_file, opt.save_inputs, opt.check, opt.costs_file,
                           simulated, p);
  setup.cfg.interlace = Interlace::parse(opt.interlace);  // --interlace: checked before any work
  setup.cfg.interlace.validate(setup.size);
  setup.cfg.validate();
  return setup;
}

/// The volume workload's scene, camera and kd tree (not stored: blocks and the visibility order
/// are walked from the root in O(log p)). radixk-run builds one per rank; the model engine one
/// for all ranks.
struct VolumeWorld {
  models::VolumeScene scene;
  models::Camera camera;
  models::KdPartition kd;
  VolumeWorld(const models::VolumeOptions& o, const ImageSize& size, bool need_range, int p)
      : scene(models::make_volume_scene(o, size, need_range)), camera(scene.camera, scene.dims), kd(scene.dims, p) {}
};

inline nlohmann::json volume_json(const FrameOptions& opt, const models::VolumeScene& scene) {
  nlohmann::json j;
  j["dims"] = {scene.dims.nx, scene.dims.ny, scene.dims.nz};
  j["data"] = scene.use_raw ? opt.volume.raw_path : std::string("procedural supernova");
  j["field_seed"] = opt.volume.seed;
  j["tf"] = scene.tf_name;
  j["view"] = models::to_string(scene.camera.view);
  j["up"] = models::to_string(scene.camera.up);
  j["zoom"] = opt.volume.zoom;
  j["projection"] = opt.volume.perspective ? "perspective" : "orthographic";
  j["step"] = opt.volume.step;
  j["footprint_brick"] = opt.footprint_brick;
  return j;
}

/// A raw volume with no --range and no range in its sidecar: its value range, measured once (one
/// pass over the file), as --range text, so that every rank uses it in both payloads and the
/// modeled payload's footprint sees the transfer function the rendered one does (an all-zero
/// volume is transparent in both). Empty when there is nothing to measure (the options' own
/// range, the sidecar's, or procedural data). radixk-run calls it on rank 0 only.
inline std::string measured_range_text(const models::VolumeOptions& o, const ImageSize& size) {
  if (o.raw_path.empty() || !o.range_text.empty()) return "";
  const models::VolumeScene s = models::make_volume_scene(o, size, true);
  if (!s.range_measured) return "";  // the sidecar's range: every rank reads it itself
  char text[80];
  std::snprintf(text, sizeof text, "%.17g,%.17g", s.lo, s.hi);
  return text;
}

/// The screen footprint of a kd block that sets its rank's box and, in the modeled payload, its
/// spans: the projected hulls of the sub-bricks of the block the transfer function may make
/// visible (models/footprint.hpp), read from `data` (filled here with the block's voxels and a
/// ghost layer when they are needed: for that, or to render with the real payload).
/// `footprint_brick` 0, or a raw file whose value range is not known (modeled payload, no
/// --range, no sidecar range), gets the block's convex hull (Camera::screen_footprint).
inline models::RowSpans volume_footprint(const VolumeWorld& w, const models::VoxelBox& block, int footprint_brick,
                                         bool modeled, models::VolumeGrid& data) {
  models::RowSpans fp;
  if (footprint_brick == 0 || (modeled && !w.scene.range_known)) {
    fp = models::hull_footprint(w.camera, block);
  } else {
    data = w.scene.data(models::with_ghost(block, w.scene.dims, 1));
    fp = models::visible_footprint(w.camera, w.scene.tf, data, block, footprint_brick);
  }
  if (footprint_brick == 0 && !modeled) data = w.scene.data(models::with_ghost(block, w.scene.dims, 1));
  return fp;
}

/// A frame's results record: the fields radixk-run writes (frame_report.hpp) for these options.
/// `engine`: "mpi", "smpi" or "model"; `cpu`: the ranks' CPU during the frame (mpirun) or null;
/// `gen_s`: rank 0's input generation; `gathered`: the image was gathered (gather_s is set);
/// `scene`: the volume workload's, else null.
inline nlohmann::json frame_record(const FrameOptions& opt, const ComposeConfig& cfg, const KTable* table,
                                   const ImageSize& size, int p, const char* format, int rep, bool warm,
                                   const Aggregate& a, const std::vector<int>& ks, const nlohmann::json& cpu,
                                   double gen_s, bool gathered, const char* engine,
                                   const models::VolumeScene* scene) {
  nlohmann::json r;
  r["repetition"] = rep;
  r["warmup"] = warm;
  r["engine"] = engine;
  r["config"] = config_json(opt.algorithm, cfg, table, size, p, format, opt.payload, opt.order, opt.seed, opt.zoom,
                            opt.boxes_per_rank, opt.empty_fraction);
  r["config"]["workload"] = opt.workload;
  r["config"]["interlace"] = cfg.interlace.to_string();
  r["restore_bytes"] = a.restore_bytes;
  r["interlace_max_s"] = a.interlace_max;
  r["restore_max_s"] = a.restore_max;
  r["config"]["start"] = opt.start;
  r["config"]["warmup_frames"] = opt.warmup;
  if (scene) {
    r["config"]["order"] = "kd";
    r["config"]["volume"] = volume_json(opt, *scene);
  }
  r["ks"] = ks;
  // total_s: barrier to this frame's final pieces, the slowest rank's
  // encode (--start raster) + composite; compose_s: without the encode.
  r["total_s"] = a.phases.frame_s;
  r["compose_s"] = a.total_max;
  r["phases"] = phases_json(a.phases, gathered);
  r["cpu"] = cpu;  // mpirun only: CPU of every rank during the frame (encode + composite)
  r["compute_sum_s"] = a.compute_sum;
  r["wait_sum_s"] = a.wait_sum;
  r["overlap_O"] = a.compute_sum + a.wait_sum > 0 ? a.compute_sum / (a.compute_sum + a.wait_sum) : 1.0;
  r["bytes_sent"] = a.bytes_sent;
  r["bytes_received"] = a.bytes_received;
  r["bytes_raw"] = a.bytes_raw;
  r["compression_ratio"] = a.bytes_sent > 0 ? static_cast<double>(a.bytes_raw) / static_cast<double>(a.bytes_sent) : 0.0;
  r["messages"] = a.messages;
  r["announcements"] = a.announcements;
  r["blended"] = a.blended;
  r["copied"] = a.copied;
  r["L"] = a.L < 0 ? nlohmann::json(nullptr) : nlohmann::json(a.L);
  r["balanced"] = a.balanced;
  r["predicted_imbalance"] = a.predicted_imbalance;
  r["measured_imbalance"] = a.measured_imbalance;
  r["redistribute_max_s"] = a.redistribute_max;
  r["gather_s"] = a.gather_max;
  r["generate_rank0_s"] = gen_s;
  r["rounds"] = a.rounds;
  return r;
}

/// The invariants every frame must keep: bytes sent == bytes received, and the final pieces
/// tile the image (`owned`). Prints what is violated (as `program`); returns whether both hold.
inline bool check_invariants(const Aggregate& a, bool owned, const char* program) {
  bool ok = owned;
  if (a.bytes_sent != a.bytes_received) {
    std::fprintf(stderr, "%s: INVARIANT VIOLATED: %llu bytes sent but %llu received\n", program,
                 static_cast<unsigned long long>(a.bytes_sent), static_cast<unsigned long long>(a.bytes_received));
    ok = false;
  }
  if (!owned) std::fprintf(stderr, "%s: INVARIANT VIOLATED: final pieces do not tile the image\n", program);
  return ok;
}

}  // namespace radixk::sim
