// kd partition of a volume into p blocks, for any p >= 1 (primes and
// non-powers of two too), and the visibility order the kd tree gives for a
// camera. Target radixk::models.
//
// Tree: a node holds a voxel box and a contiguous range of ranks
// [first, first + n). A node with n = 1 is the block of rank `first`.
// Otherwise it is split across its longest axis (ties: x before y before z)
// into a low child with a = floor(n / 2) ranks and a high child with n - a
// ranks, at the plane lo + c, c = round(L * a / n) clamped to [1, L - 1]
// (L = the box's length on that axis): block volumes are proportional to
// rank counts, so every block has about voxels / p voxels. The low child
// takes ranks [first, first + a). If the box is too thin to give each of the
// a (or n - a) ranks a voxel at that plane, a is moved to the nearest count
// that fits, so every block is nonempty whenever p <= voxels.
//
// Memory: the tree is never stored. block(rank), position_of and rank_at
// walk it from the root in O(log p) time and O(1) memory, so at 32K ranks in
// one SMPI address space no rank needs a p-sized array (VisibilityOrder's
// explicit list is p-sized; use it when that is affordable).
//
// Visibility: at each split the child on the camera side (low_side_first,
// camera.hpp) comes first, so along every ray the blocks are met in the
// order of their positions. Rank i is block i.
#pragma once

#include <cstdint>
#include <vector>

#include "radixk/models/camera.hpp"
#include "radixk/models/volume.hpp"
#include "radixk/visibility_order.hpp"

namespace radixk {
namespace models {

/// One split of the kd tree: a node's box is cut on `axis` at `plane`
/// (low child [lo, plane), high child [plane, hi)); the low child has ranks
/// [first, first + low_count), the high child the next high_count ranks.
struct KdSplit {
  int axis = 0;
  std::int64_t plane = 0;
  int first = 0, low_count = 0, high_count = 0;
};

class KdPartition {
 public:
  /// Throws Error unless 1 <= p <= dims.voxels() (and dims are valid).
  KdPartition(const Dims3& dims, int p);

  const Dims3& dims() const { return dims_; }
  int size() const { return p_; }

  /// Voxel box of rank `rank`'s block. O(log p). Throws Error for a rank
  /// outside [0, p).
  VoxelBox block(int rank) const;
  /// Every block, in rank order (O(p) memory; for tests and small p).
  std::vector<VoxelBox> blocks() const;
  /// The splits from the root down to rank's block (O(log p) entries).
  std::vector<KdSplit> path(int rank) const;

  /// Position of `rank` in the front-to-back order for `camera` (0 = front). O(log p).
  int position_of(int rank, const Camera& camera) const;
  /// Rank at `position` in the front-to-back order. O(log p).
  int rank_at(int position, const Camera& camera) const;
  /// The whole order, front to back (ranks). O(p) memory.
  std::vector<int> visibility_order(const Camera& camera) const;
  /// The same as a VisibilityOrder, computed pointwise by walking the tree
  /// (O(log p) per lookup, O(1) memory: what every rank uses at 32K ranks).
  VisibilityOrder order(const Camera& camera) const;
  /// The same as an explicit list (O(p) memory; faster lookups for small p).
  VisibilityOrder explicit_order(const Camera& camera) const;

  /// The split of a node (box, n ranks starting at first), n >= 2.
  static KdSplit split_node(const VoxelBox& box, int first, int n);

 private:
  Dims3 dims_;
  int p_ = 1;
};

}  // namespace models
}  // namespace radixk
