// radixk-sim --engine model: one compositing configuration on the model
// engine (models/include/radixk/models/engine.hpp) instead of SMPI. It takes
// radixk-run's own options (sim/run_config.hpp, parsed from the same
// argument list radixk-sim would give smpirun), makes every rank's input in
// this one process (index-only images, as radixk-run's modeled payload
// does: synthetic boxes, or the volume's kd blocks and their footprints,
// the scene and camera built once), runs each frame for all p ranks with
// models::simulate_frame, aggregates the ranks' statistics as radixk-run's
// reductions do (frame_results.hpp) and writes the same results records,
// plus "engine": "model", and the same summary. No MPI, no SimGrid.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "radixk/platforms/machine.hpp"

namespace radixk::sim {

/// What the model engine is given besides radixk-run's options.
struct ModelRun {
  const platforms::Machine* machine = nullptr;
  const platforms::Allocation* allocation = nullptr;
  bool limit_check = true;  ///< refuse a p whose estimated memory exceeds what is available
  /// If not empty: the engine's own counters per frame (what the frame cost to simulate: flows,
  /// solves, solved entries, event batches; not part of the results records, which keep SMPI's
  /// fields) are written there as JSON, atomically (radixk-sim: RUN_DIR/engine-stats.json).
  std::string stats_path;
  /// NetModelOptions::resolve_fraction; negative: the default (0.05). A record made with another
  /// value says so ("model_resolve_fraction").
  double resolve_fraction = -1;
};

/// Parses and checks radixk-run's options `args` for the model engine (everything radixk-run
/// checks, plus what the model cannot honour: those are refused naming --engine smpi), checks
/// that the machine's routes can be modelled and the memory estimate, and runs nothing. Throws
/// Error with the message. Called before the run (radixk-sim's "options valid" step).
std::uint64_t validate_model_run(const ModelRun& run, const std::vector<std::string>& args);

/// The same checks, then every frame. Returns radixk-run's exit code: 0, or 3 when an invariant
/// failed; throws Error for bad input.
int run_model(const ModelRun& run, const std::vector<std::string>& args);

/// Estimated peak memory of a model run (bytes) for p ranks: every rank's input index, the
/// engine's per-rank state, what a round's messages in flight hold (requests, flows, pieces, the
/// solver's share) and what is kept of every message (model_run.cpp says how the figures were
/// measured). `index_rows` is a rank's rows of nonempty pixels (its index costs about two runs
/// per row); `messages_per_rank` what a rank sends in a frame (the sum of k - 1 over the rounds,
/// plus the fold's and balancing's redistribution); `concurrent_per_rank` the most it has in
/// flight at once (the largest k - 1, twice when balancing may redistribute); `gathered_boxes`
/// the boxes balancing gathers (p x boxes per rank when it may balance, else 0), held once.
std::uint64_t model_memory_estimate(std::int64_t p, std::int64_t index_rows, std::int64_t messages_per_rank,
                                    std::int64_t concurrent_per_rank, std::int64_t gathered_boxes = 0);

}  // namespace radixk::sim
