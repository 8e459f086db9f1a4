// radixk::models::simulate_frame: one compositing frame of every rank of a modelled machine,
// in this process, on the model engine (engine.hpp): each rank runs the library's own round
// engine (radixk/compositor.hpp, BasicCompositor<F, ModelTransport>) with the modeled payload
// (index-only pieces: true message sizes, no pixels), and the world times its messages with the
// network model and its compute with cfg.costs. Not a second implementation of Radix-k: the
// schedule, fold, partitions, L and the balancing decision, piece boxes and RLE message sizes
// are the compositor's; only the transport differs from the MPI and SMPI runs.
//
//   NetTopology topo(machine, allocation);
//   auto stats = simulate_frame<RGBA32F>(topo, images, boxes, order, cfg);  // per rank
#pragma once

#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "radixk/compositor.hpp"
#include "radixk/models/engine.hpp"

namespace radixk::models {

/// What simulate_frame learned besides the ranks' stats.
struct FrameReport {
  EngineStats engine;
  /// Every rank's final piece (extent), rank order (for the ownership check).
  std::vector<PixelRange> pieces;
};

namespace detail {
inline void* plain_allocate(std::size_t bytes, void*) { return ::operator new(bytes); }
inline void plain_free(void* p, std::size_t, void*) { ::operator delete(p); }
}  // namespace detail

namespace detail {
// simulate_frame's body; `consume` (the same vector as `images`, or nullptr) hands each rank's
// input over to its compositor.
template <class F>
std::vector<RankStats> simulate_frame_impl(NetTopology& topo, const std::vector<EncodedImage<F>>& images,
                                           std::vector<EncodedImage<F>>* consume,
                                           const std::vector<std::vector<Box>>& boxes, const VisibilityOrder& order,
                                           const ComposeConfig& cfg, const EngineOptions& options,
                                           FrameReport* report) {
  const int p = static_cast<int>(images.size());
  if (p < 1) throw Error("simulate_frame: no ranks");
  if (boxes.size() != images.size())
    throw Error("simulate_frame: " + std::to_string(images.size()) + " images but " + std::to_string(boxes.size()) +
                " box lists");
  if (cfg.payload != PayloadWork::index_only)
    throw Error("the model engine composites the modeled payload only (index-only pieces); use --engine smpi for "
                "--payload real");
  ModelWorld world(topo, p, options);
  // The modeled payload's message buffer: the model copies no modeled bytes, so plain memory
  // serves (SMPI needs its shared malloc for the same role).
  PixelAllocator shared;
  shared.allocate = plain_allocate;
  shared.deallocate = plain_free;
  std::vector<std::unique_ptr<BasicCompositor<F, ModelTransport>>> comps;
  comps.reserve(static_cast<std::size_t>(p));
  std::vector<EncodedView<F>> views;  // the tasks hold references: these outlive them
  if (!consume) {
    views.reserve(static_cast<std::size_t>(p));
    for (const auto& img : images) views.push_back(img.view());
  }
  std::vector<Task<void>> tasks;
  tasks.reserve(static_cast<std::size_t>(p));
  for (int r = 0; r < p; ++r) {
    comps.push_back(std::make_unique<BasicCompositor<F, ModelTransport>>(nullptr, &shared));
    const auto ur = static_cast<std::size_t>(r);
    tasks.push_back(consume ? comps[ur]->compose_task(world.transport(r), std::move((*consume)[ur]), boxes[ur], order, cfg)
                            : comps[ur]->compose_task(world.transport(r), views[ur], boxes[ur], order, cfg));
  }
  world.run(tasks);
  std::vector<RankStats> stats;
  stats.reserve(static_cast<std::size_t>(p));
  for (auto& c : comps) stats.push_back(c->stats());
  if (report) {
    report->engine = world.stats();
    report->pieces.clear();
    for (const auto& s : stats) report->pieces.push_back(s.final_piece);
  }
  // Rank 0's compositor owns the directory and buffer every rank's uses: destroy it last.
  for (std::size_t r = comps.size(); r-- > 0;) comps[r].reset();
  return stats;
}
}  // namespace detail

/// Runs one frame of p = images.size() ranks: images[r] and boxes[r] are rank r's input (an
/// index-only EncodedImage covering the frame, and its bounding boxes), `order` the visibility
/// order. cfg.payload must be PayloadWork::index_only; cfg.charge is not used (each rank's clock
/// is charged cfg.costs by the world). Returns every rank's RankStats, times in simulated seconds.
template <class F>
std::vector<RankStats> simulate_frame(NetTopology& topo, const std::vector<EncodedImage<F>>& images,
                                      const std::vector<std::vector<Box>>& boxes, const VisibilityOrder& order,
                                      const ComposeConfig& cfg, const EngineOptions& options = {},
                                      FrameReport* report = nullptr) {
  return detail::simulate_frame_impl<F>(topo, images, nullptr, boxes, order, cfg, options, report);
}

/// The same, consuming the inputs: each rank's image is handed to its compositor, which frees its
/// index once round 0 has cut it, so the frame's peak holds no rank's whole input (the images are
/// left empty). For a frame whose inputs are not needed again (the last of a run).
template <class F>
std::vector<RankStats> simulate_frame(NetTopology& topo, std::vector<EncodedImage<F>>&& images,
                                      const std::vector<std::vector<Box>>& boxes, const VisibilityOrder& order,
                                      const ComposeConfig& cfg, const EngineOptions& options = {},
                                      FrameReport* report = nullptr) {
  return detail::simulate_frame_impl<F>(topo, images, &images, boxes, order, cfg, options, report);
}

}  // namespace radixk::models
