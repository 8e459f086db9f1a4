// Screen footprints of kd blocks without rendering: the pixels a render of
// the block can make nonempty, as several spans per row (the modeled
// payload's index and the rank's box). Target radixk::models.
//
// hull_footprint: Camera::screen_footprint (the convex hull of the block's
// 8 projected corners, one span per row) in this form.
//
// visible_footprint: the block is cut into sub-bricks of `brick`^3 voxels
// (the last ones per axis shorter); a sub-brick S is kept unless the
// transfer function is exactly transparent (sigma 0) over the whole value
// range [min, max] of the voxels with_ghost(S, dims, 1). Why that is
// conservative (raycast.hpp, volume.hpp): a block takes the samples q in its
// half-open box, so every sample lies in exactly one sub-brick S; trilinear
// interpolation at q in S reads the voxels floor(q - 0.5) and + 1 per axis,
// clamped to the volume, all inside with_ghost(S, dims, 1); an interpolated
// value is a convex combination of those voxels, so within their [min, max]
// up to rounding (TransferFunction::may_be_opaque widens for it); a sample
// with sigma 0 is skipped and early termination is off, so a pixel is
// nonempty (alpha > 0) only if its ray takes a sample with sigma > 0, i.e.
// in a kept sub-brick. The footprint is the union over kept sub-bricks of
// Camera::screen_footprint (which contains every pixel whose ray meets the
// box, tested against the ray caster), per row: kept sub-bricks adjacent
// along x are first joined into one box (the projection of a union of
// boxes is the union of their projections: nothing is added), each row's
// spans are sorted and merged, and the result is clipped to
// screen_box(block). Tested against renders (models test Footprint.*).
//
// Cost: O(block voxels) to classify plus O(rows of the kept boxes' hulls);
// memory: one byte per sub-brick, the spans of the kept boxes (freed on
// return) and the result. Nothing global: every rank of one SMPI process
// calls this on its own data.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "radixk/models/camera.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/models/volume.hpp"
#include "radixk/types.hpp"

namespace radixk {
namespace models {

/// Several disjoint spans per row, ascending: row y (box.y0 <= y < box.y1)
/// has spans[row_start[y - box.y0] .. row_start[y - box.y0 + 1]), each a
/// half-open [x0, x1) inside [box.x0, box.x1), not touching the next one.
/// `box` is the spans' bounding box (empty, with no rows, when there are
/// no spans). The form encode_index_only_spans (rle.hpp) takes.
struct RowSpans {
  Box box{0, 0, 0, 0};
  std::vector<std::size_t> row_start;  ///< box rows + 1 entries, or none
  std::vector<std::pair<std::int64_t, std::int64_t>> spans;

  /// Pixels covered.
  std::uint64_t area() const;
  /// Whether pixel (x, y) is covered. O(log spans of the row).
  bool contains(std::int64_t x, std::int64_t y) const;
};

/// Counts of visible_footprint's classification.
struct BrickStats {
  std::uint64_t bricks = 0;  ///< sub-bricks of the block
  std::uint64_t kept = 0;    ///< those the transfer function may make visible
  std::uint64_t boxes = 0;   ///< projected boxes after joining kept neighbours along x
};

/// The sub-brick edge visible_footprint uses by default, in voxels.
inline constexpr int kFootprintBrick = 4;

/// Camera::screen_footprint(block) as RowSpans (rows with no span dropped
/// from the ends; box = their bounding box, inside screen_box(block)).
RowSpans hull_footprint(const Camera& camera, const VoxelBox& block);

/// The union of the projected hulls of the block's sub-bricks that the
/// transfer function may make visible (see the top of this file). `data`
/// must store with_ghost(block, dims, 1) (what the ray caster reads) of the
/// camera's volume; brick >= 1. Throws Error naming the problem otherwise.
RowSpans visible_footprint(const Camera& camera, const TransferFunction& tf, const VolumeGrid& data,
                           const VoxelBox& block, int brick = kFootprintBrick, BrickStats* stats = nullptr);

}  // namespace models
}  // namespace radixk
