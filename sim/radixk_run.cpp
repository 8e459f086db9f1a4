// radixk-run: one compositing configuration, as an MPI program. The same
// source is built against Open MPI (radixk-run, run with mpirun) and against
// SimGrid SMPI (libradixk-run-smpi.so, run with smpirun); under SMPI the
// timers report simulated time.
//
// Every rank generates its own input (models/): a synthetic image, or with
// --workload volume its kd block of the volume rendered into an encoded
// image (--payload modeled: only the block's footprint, no pixels: the
// projected hulls of its sub-bricks the transfer function may make visible,
// models/footprint.hpp); all ranks composite with radixk::mpi::Compositor, and rank 0 prints a summary and
// writes the results. Invariants are checked on every run and fail the run
// (exit 3) when violated: bytes sent == bytes received, every final pixel
// owned by exactly one rank, and with --check the gathered image equals the
// serial reference composite of the same inputs (volume: the single-pass
// serial render of the whole volume). Rendering happens before the
// composite and is never charged: total_s is the composite alone, from each
// rank's framebuffer (--start raster, encoding timed) or from its encoded
// image (--start encoded). --inputs DIR composites a --save-inputs folder
// instead of generating (sim/inputs.hpp); --warmup frames run first and
// stay out of the medians; the results file is sim/frame_report.hpp's.
#include <mpi.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "radixk/imageio.hpp"
#include "radixk/ktable_json.hpp"
#include "radixk/models/camera.hpp"
#include "radixk/models/footprint.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/models/synthetic.hpp"
#include "radixk/models/volume_cli.hpp"
#include "radixk/mpi/compose.hpp"
#include "preflight.hpp"
#include "inputs.hpp"
#include "run_support.hpp"

#ifdef RADIXK_SMPI
#include <smpi/smpi.h>
#endif
#ifndef RADIXK_VERSION
#define RADIXK_VERSION "unknown"
#endif

using namespace radixk;
using nlohmann::json;

namespace {

#ifdef RADIXK_SMPI
constexpr bool kSmpi = true;
// Compute time is charged, not measured: smpi_execute_benched advances this
// rank's simulated clock by exactly `seconds` (with simulate-computation:no).
void charge_smpi(double seconds, void*) { smpi_execute_benched(seconds); }
void* shared_alloc(std::size_t bytes, void*) { return SMPI_SHARED_MALLOC(bytes); }
void shared_free(void* p, std::size_t, void*) { SMPI_SHARED_FREE(p); }
#else
constexpr bool kSmpi = false;
#endif

// This rank's part of the volume workload: the scene, camera, kd tree and its own block. Built
// per rank, nothing shared.
struct VolumeRank : sim::VolumeWorld {
  models::VoxelBox block;
  VolumeRank(const models::VolumeOptions& o, const ImageSize& size, bool need_range, int p, int rank)
      : VolumeWorld(o, size, need_range, p), block(kd.block(rank)) {}
};

// MPI_Reduce, except on one rank: SimGrid 3.32's ompi reduce selector
// aborts ("Actor pid=-1 is gone") on a communicator of size 1.
void reduce(const void* in, void* out, int count, MPI_Datatype type, MPI_Op op, MPI_Comm comm) {
  int p = 1, size = 0;
  RADIXK_MPI(MPI_Comm_size(comm, &p));
  if (p == 1) {
    RADIXK_MPI(MPI_Type_size(type, &size));
    std::memcpy(out, in, static_cast<std::size_t>(count) * static_cast<std::size_t>(size));
    return;
  }
  RADIXK_MPI(MPI_Reduce(in, out, count, type, op, 0, comm));
}

sim::Aggregate aggregate(MPI_Comm comm, const mpi::RankStats& st, double encode_s) {
  // This rank's tally, reduced element-wise to rank 0 (frame_results.hpp).
  const sim::FrameTally mine = sim::tally(st, encode_s);
  sim::FrameTally all = mine;
  reduce(mine.mx.data(), all.mx.data(), static_cast<int>(mine.mx.size()), MPI_DOUBLE, MPI_MAX, comm);
  reduce(mine.sm.data(), all.sm.data(), static_cast<int>(mine.sm.size()), MPI_DOUBLE, MPI_SUM, comm);
  reduce(mine.cnt.data(), all.cnt.data(), static_cast<int>(mine.cnt.size()), MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm);
  return sim::finish_aggregate(all, st);
}

// A raw volume with no --range and no range in its sidecar: rank 0 measures
// the value range once and every rank uses it (sim::measured_range_text).
models::VolumeOptions volume_options_with_range(MPI_Comm comm, const models::VolumeOptions& o, const ImageSize& size) {
  models::VolumeOptions with = o;
  if (o.raw_path.empty() || !o.range_text.empty()) return with;
  int p = 1, rank = 0;
  MPI_Comm_size(comm, &p);
  MPI_Comm_rank(comm, &rank);
  char text[80] = {0};
  sim::collectively(comm, [&] {
    if (rank == 0) std::snprintf(text, sizeof text, "%s", sim::measured_range_text(o, size).c_str());
  });
  if (p > 1) RADIXK_MPI(MPI_Bcast(text, sizeof text, MPI_CHAR, 0, comm));
  with.range_text = text;  // empty: the sidecar's range, which every rank reads itself
  return with;
}

template <class F>
int run(MPI_Comm comm, const sim::FrameOptions& opt, const ImageSize& size, ComposeConfig cfg, const KTable* table,
        const sim::InputsMeta* saved) {
  int p = 1, rank = 0;
  MPI_Comm_size(comm, &p);
  MPI_Comm_rank(comm, &rank);
  models::SyntheticParams sp = sim::synthetic_params(opt, size, p);
  const bool modeled = cfg.payload == PayloadWork::index_only;
  const bool volume = opt.workload == "volume";
  std::unique_ptr<VolumeRank> vol;
  VisibilityOrder order = VisibilityOrder::identity(p);
  std::vector<Box> boxes;
  // Set-up errors (a raw file that cannot be read, say) stop every rank together.
  const models::VolumeOptions vo = volume ? volume_options_with_range(comm, opt.volume, size) : opt.volume;
  sim::setup_check(comm, kSmpi, [&] {
  if (volume) {
    // Rank r renders kd block r; the order is the kd tree's for this view.
    vol = std::make_unique<VolumeRank>(vo, size, !modeled, p, rank);
    order = vol->kd.order(vol->camera);
  } else if (saved) {
    order = sim::order_of(*saved);
    boxes = saved->boxes[static_cast<std::size_t>(rank)];
  } else {
    models::validate(sp);
    order = VisibilityOrder::from_name(opt.order, p, opt.seed);
    boxes = models::boxes_for_rank(sp, rank);
  }
  });

  cfg.record_events = !opt.phase_log.empty();
  PixelAllocator shared;
#ifdef RADIXK_SMPI
  shared.allocate = shared_alloc;
  shared.deallocate = shared_free;
#endif
  mpi::Compositor<F> comp(nullptr, modeled ? &shared : nullptr);
  EncodedImage<F> input;
  Raster<F> raster;  // --start raster: the rank's framebuffer, encoded inside every timed frame
  const bool from_raster = opt.start == "raster";
  const double g0 = MPI_Wtime();
  if (saved) {
    // Every rank reads its own file; a bad file anywhere stops every rank here.
    sim::load_rank_input_collective<F>(comm, *saved, raster);
    if (!from_raster) encode(raster, boxes, input);
  } else if (volume) {
    // The rank's box, in both payloads: the bounding box of its footprint
    // (sim::volume_footprint).
    models::VolumeGrid data;
    const models::RowSpans fp = sim::volume_footprint(*vol, vol->block, opt.footprint_brick, modeled, data);
    if (!fp.box.empty()) boxes.push_back(fp.box);
    if (modeled) {
      // No rendering: the footprint's spans, all "nonempty".
      encode_index_only_spans(size, fp.box.y0, fp.row_start, fp.spans, input);
    } else if constexpr (std::is_same<F, RGBA32F>::value) {
      const models::RayCaster caster(vol->camera, vol->scene.tf, opt.volume.step);
      caster.render_block(data, vol->block, boxes, input);  // nothing lit outside the footprint
    } else {
      throw Error("--workload volume renders rgba32f");  // make_setup rejects this first
    }
  } else if (modeled) {
    encode_index_only(size, boxes, input);  // the index is real, the pixels are not made
  } else {
    models::encode_rank(sp, rank, input);
  }
  if (from_raster && !saved) {
    // The framebuffer a renderer would hand over: the generated image, decoded.
    raster = Raster<F>(size);
    decode_into(input.view(), raster);
  }
  if (cfg.charge && !from_raster)
    cfg.charge(cfg.costs.encode_seconds(static_cast<double>(union_area(boxes))), cfg.charge_ctx);
  const double gen_s = MPI_Wtime() - g0;
  if (!opt.save_inputs.empty()) {
    json gen;
    gen["program"] = "radixk-run";
    gen["version"] = RADIXK_VERSION;
    gen["workload"] = opt.workload;
    gen["seed"] = opt.seed;
    gen["zoom"] = opt.zoom;
    gen["boxes_per_rank"] = opt.boxes_per_rank;
    gen["empty_fraction"] = opt.empty_fraction;
    gen["order"] = opt.order;
    ExrOptions exr;
    exr.compression = opt.save_compression == "none" ? ExrOptions::Compression::none : ExrOptions::Compression::zip;
    sim::collectively(comm, [&] { sim::save_inputs(opt.save_inputs, rank, input.view(), sp, order, gen, comm, exr); });
  }

  int failures = 0;
  json runs = json::array(), warmups = json::array();
  // A write that failed on rank 0, shared at the next frame (under SMPI at the end, so that
  // no message is added between the timed frames) and after the last.
  sim::DeferredError late;
  for (int frame = 0; frame < opt.warmup + opt.repeat; ++frame) {
    if (frame > 0 && !kSmpi) late.agree(comm);
    // Warm-up frames first (buffers grow and pages are touched there); they
    // are reported apart and never enter the medians.
    const bool warm = frame < opt.warmup;
    const int rep = warm ? frame : frame - opt.warmup;
    RADIXK_MPI(MPI_Barrier(comm));
    const sim::CpuSample cpu0 = sim::CpuSample::now();
    if (from_raster) comp.compose(comm, raster, boxes, order, cfg);
    else comp.compose(comm, input.view(), boxes, order, cfg);
    const json cpu = kSmpi ? json(nullptr) : sim::cpu_json(comm, cpu0, reduce);
    const double encode_s = from_raster ? comp.encode_s() : 0.0;
    const mpi::RankStats st = comp.stats();
    // Ownership: every pixel of the final image owned by exactly one rank.
    const bool owned = sim::check_ownership(comm, st.final_piece, size);
    Raster<F> img;
    const bool last = !warm && rep == opt.repeat - 1;
    const bool need_image = (opt.check && !warm) || (!opt.output.empty() && last);
    if (need_image) img = comp.gather(comm, 0);
    if (!opt.phase_log.empty() && !warm)
      sim::collectively(comm, [&] {
        sim::write_phase_log(comm, opt.phase_log, comp.stats(), rep, from_raster ? encode_s : gen_s);
      });
    const sim::Aggregate a = aggregate(comm, comp.stats(), encode_s);
    if (rank != 0) continue;
    json r = sim::frame_record(opt, cfg, table, size, p, F::name, rep, warm, a, st.ks, cpu, gen_s, need_image,
                               kSmpi ? "smpi" : "mpi", volume ? &vol->scene : nullptr);
    if (saved) {
      // What made the images is the folder's, not this run's defaults.
      r["config"]["inputs"] = saved->dir;
      r["config"]["order"] = "saved";
      r["config"]["generator"] = saved->generator;
      for (const char* key : {"seed", "zoom", "boxes_per_rank", "empty_fraction"})
        r["config"][key] = saved->generator.is_object() && saved->generator.contains(key) ? saved->generator[key]
                                                                                          : json(nullptr);
    }
    bool ok = sim::check_invariants(a, owned, "radixk-run");
    if (opt.check && !warm) {
      double err = 0, tol = 0;
      if (volume) {
        if constexpr (std::is_same<F, RGBA32F>::value) {
          err = sim::check_against_volume(img, vol->scene, vol->camera, opt.volume.step);
          tol = models::kVolumeCheckTolerance;
        }
      } else if (saved) {
        err = sim::check_against_files<F>(img, *saved);
        tol = sim::check_tolerance<F>(p);
      } else {
        err = sim::check_against_reference<F>(img, sp, order);
        tol = sim::check_tolerance<F>(p);
      }
      r["check_max_abs_error"] = err;
      r["check_tolerance"] = tol;
      if (!(err <= tol)) {
        std::fprintf(stderr, "radixk-run: CHECK FAILED: max abs error %.3g > tolerance %.3g\n", err, tol);
        ok = false;
      }
    }
    if (!opt.output.empty() && last) late.run([&] { sim::write_output(opt.output, img); });
    if (!sim::file_record(r, ok, warm, opt.quiet, warmups, runs)) ++failures;
    if (!opt.json_file.empty())
      late.run([&] { sim::write_run_json(opt.json_file, "radixk-run", RADIXK_VERSION, warmups, runs); });
  }
  late.agree(comm);
  if (rank == 0 && !opt.quiet && opt.repeat > 1) sim::print_medians(runs);
  int f = failures;
  RADIXK_MPI(MPI_Bcast(&f, 1, MPI_INT, 0, comm));
  return f ? 3 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, p = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &p);
  sim::FrameOptions opt(kSmpi);
  CLI::App app{"radixk-run: composite one synthetic frame with Radix-k over MPI (same source under mpirun and smpirun)"};
  sim::add_run_options(app, opt, kSmpi);
  int code = 0;
  bool working = false;  // past the set-up: an error on one rank must end all of them
  try {
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      if (rank == 0) code = app.exit(e);
      else code = e.get_exit_code();
      MPI_Finalize();
      return code;
    }
    sim::check_run_options(app, opt, kSmpi);
    // The ranks the run is for: radixk-sim checks the options on one simulated rank for --validate-procs.
    const int procs = opt.validate_only && opt.validate_procs > 0 ? opt.validate_procs : p;
    if (!opt.inputs.empty() && opt.payload == "modeled")
      throw Error("--inputs needs real pixels: use --payload real (the modeled payload makes its own index-only images)");
    std::unique_ptr<sim::InputsMeta> saved;
    if (!opt.inputs.empty()) {
      // The folder decides the frame: refuse what contradicts it, take the rest.
      for (const char* gen : {"--seed", "--zoom", "--boxes-per-rank", "--empty-fraction", "--order", "--workload"})
        if (app.count(gen) > 0)
          throw Error(std::string("--inputs: ") + gen + " describes generated images; the saved ones are fixed (drop it)");
      if (!opt.save_inputs.empty()) throw Error("--inputs with --save-inputs: copy the folder instead");
      saved = std::make_unique<sim::InputsMeta>(sim::read_inputs_meta(opt.inputs));
      sim::match_inputs(*saved, procs, opt.width, opt.height, opt.megapixels, app.count("--format") > 0, opt.format);
      opt.width = saved->size.width;
      opt.height = saved->size.height;
      opt.megapixels = 0;
      opt.format = saved->format;
    }
    sim::Setup setup = sim::make_setup(opt, kSmpi, procs);
    // Rank 0 writes the outputs and checks them; under SMPI every rank checks (one process, the
    // same verdict) and no message is needed.
    sim::setup_check(MPI_COMM_WORLD, kSmpi, [&] {
      if (rank == 0 || kSmpi) sim::check_outputs(opt);
      if (opt.validate_only) sim::validate_workload(opt, setup.size, opt.validate_procs > 0 ? opt.validate_procs : p);
    });
    if (opt.validate_only) {
      if (rank == 0) std::printf("radixk-run: options valid\n");
      MPI_Finalize();
      return 0;
    }
    working = true;
    setup.cfg.wait_sleep_us = opt.wait_sleep_us;
#ifdef RADIXK_SMPI
    if (setup.charging) {
      setup.cfg.charge = charge_smpi;
      setup.cfg.charge_ctx = nullptr;
    }
#endif
    const sim::InputsMeta* in = saved.get();
    if (setup.format == "rgba32f") code = run<RGBA32F>(MPI_COMM_WORLD, opt, setup.size, setup.cfg, setup.table, in);
    else if (setup.format == "rgba8") code = run<RGBA8>(MPI_COMM_WORLD, opt, setup.size, setup.cfg, setup.table, in);
    else code = run<RGBAZ32F>(MPI_COMM_WORLD, opt, setup.size, setup.cfg, setup.table, in);
  } catch (const std::exception& e) {
    // Input errors are found identically on every rank (same arguments), and
    // a CollectiveError was thrown on every rank: rank 0 speaks for all. Any
    // other error once the work started (a rank-local failure) is printed by
    // the rank that saw it, and ends the whole job: the other ranks may be
    // waiting for it in a collective.
    const bool collective = dynamic_cast<const sim::CollectiveError*>(&e) != nullptr;
    const bool input_error = !working && dynamic_cast<const Error*>(&e) != nullptr;
    if (rank == 0 || !(collective || input_error)) std::fprintf(stderr, "radixk-run: error: %s\n", e.what());
    code = 2;
    if (!collective && !input_error && p > 1) {
      std::fprintf(stderr, "radixk-run: rank %d failed alone; aborting all %d ranks\n", rank, p);
      std::fflush(stderr);
      MPI_Abort(MPI_COMM_WORLD, code);
    }
  }
  MPI_Finalize();
  return code;
}
