#include "radixk/models/kd_partition.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

namespace radixk {
namespace models {
namespace {

struct Node {
  VoxelBox box;
  int first, n;
};

// The two children of a node (n >= 2) and the split between them.
KdSplit children(const Node& nd, Node& lo, Node& hi) {
  const KdSplit s = KdPartition::split_node(nd.box, nd.first, nd.n);
  const auto ax = static_cast<std::size_t>(s.axis);
  lo = nd;
  hi = nd;
  lo.box.hi[ax] = s.plane;
  lo.n = s.low_count;
  hi.box.lo[ax] = s.plane;
  hi.first = nd.first + s.low_count;
  hi.n = s.high_count;
  return s;
}

void check_camera(const Camera& camera, const Dims3& dims) {
  if (camera.dims() != dims)
    throw Error("kd partition of a " + to_string(dims) + " volume: the camera was made for a " +
                to_string(camera.dims()) + " volume; make it with the same dims");
}

void check_index(int v, int p, const char* what) {
  if (v < 0 || v >= p)
    throw Error(std::string("kd partition: ") + what + " " + std::to_string(v) + " is outside [0, " +
                std::to_string(p) + ")");
}

}  // namespace

KdPartition::KdPartition(const Dims3& dims, int p) : dims_(dims), p_(p) {
  validate(dims);
  if (p < 1) throw Error("kd partition: p = " + std::to_string(p) + " blocks; p must be at least 1");
  if (static_cast<std::uint64_t>(p) > dims.voxels())
    throw Error("kd partition: p = " + std::to_string(p) + " blocks but the " + to_string(dims) +
                " volume has only " + std::to_string(dims.voxels()) + " voxels; use a finer volume or fewer ranks");
}

KdSplit KdPartition::split_node(const VoxelBox& box, int first, int n) {
  if (n < 2) throw Error("kd split of a node with " + std::to_string(n) + " ranks: a node needs at least 2 to split");
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (box.extent(a) > box.extent(axis)) axis = a;
  const std::int64_t L = box.extent(axis);
  if (L < 2 || box.voxels() < static_cast<std::uint64_t>(n))
    throw Error("kd split: block " + to_string(box) + " has too few voxels for " + std::to_string(n) + " ranks");
  // Cross-section: voxels per plane across the split axis.
  const std::uint64_t S = box.voxels() / static_cast<std::uint64_t>(L);
  std::int64_t a = n / 2;
  std::int64_t c = std::llround(static_cast<double>(L) * static_cast<double>(a) / static_cast<double>(n));
  c = std::min<std::int64_t>(L - 1, std::max<std::int64_t>(1, c));
  // Each child needs a voxel per rank: a <= c S and n - a <= (L - c) S; the
  // interval [amin, amax] is never empty since n <= L S.
  const auto cap = [n](std::uint64_t v) {
    return static_cast<std::int64_t>(std::min<std::uint64_t>(v, static_cast<std::uint64_t>(n - 1)));
  };
  const std::int64_t amax = cap(static_cast<std::uint64_t>(c) * S);
  const std::int64_t amin = std::max<std::int64_t>(1, n - cap(static_cast<std::uint64_t>(L - c) * S));
  a = std::min(amax, std::max(amin, a));
  KdSplit s;
  s.axis = axis;
  s.plane = box.lo[static_cast<std::size_t>(axis)] + c;
  s.first = first;
  s.low_count = static_cast<int>(a);
  s.high_count = n - static_cast<int>(a);
  return s;
}

std::vector<KdSplit> KdPartition::path(int rank) const {
  check_index(rank, p_, "rank");
  std::vector<KdSplit> out;
  Node nd{whole_box(dims_), 0, p_};
  while (nd.n > 1) {
    Node lo, hi;
    out.push_back(children(nd, lo, hi));
    nd = rank < hi.first ? lo : hi;
  }
  return out;
}

VoxelBox KdPartition::block(int rank) const {
  check_index(rank, p_, "rank");
  Node nd{whole_box(dims_), 0, p_};
  while (nd.n > 1) {
    Node lo, hi;
    children(nd, lo, hi);
    nd = rank < hi.first ? lo : hi;
  }
  return nd.box;
}

std::vector<VoxelBox> KdPartition::blocks() const {
  std::vector<VoxelBox> out(static_cast<std::size_t>(p_));
  std::vector<Node> stack{{whole_box(dims_), 0, p_}};  // depth-first, each node once: O(p)
  while (!stack.empty()) {
    const Node nd = stack.back();
    stack.pop_back();
    if (nd.n == 1) {
      out[static_cast<std::size_t>(nd.first)] = nd.box;
      continue;
    }
    Node lo, hi;
    children(nd, lo, hi);
    stack.push_back(lo);
    stack.push_back(hi);
  }
  return out;
}

int KdPartition::position_of(int rank, const Camera& camera) const {
  check_camera(camera, dims_);
  check_index(rank, p_, "rank");
  Node nd{whole_box(dims_), 0, p_};
  int pos = 0;
  while (nd.n > 1) {
    Node lo, hi;
    const KdSplit s = children(nd, lo, hi);
    const bool low_first = low_side_first(camera, s.axis, static_cast<double>(s.plane));
    if (rank < hi.first) {
      if (!low_first) pos += hi.n;
      nd = lo;
    } else {
      if (low_first) pos += lo.n;
      nd = hi;
    }
  }
  return pos;
}

int KdPartition::rank_at(int position, const Camera& camera) const {
  check_camera(camera, dims_);
  check_index(position, p_, "position");
  Node nd{whole_box(dims_), 0, p_};
  int pos = position;
  while (nd.n > 1) {
    Node lo, hi;
    const KdSplit s = children(nd, lo, hi);
    const bool low_first = low_side_first(camera, s.axis, static_cast<double>(s.plane));
    const Node& front = low_first ? lo : hi;
    const Node& back = low_first ? hi : lo;
    if (pos < front.n) {
      nd = front;
    } else {
      pos -= front.n;
      nd = back;
    }
  }
  return nd.first;
}

std::vector<int> KdPartition::visibility_order(const Camera& camera) const {
  check_camera(camera, dims_);
  std::vector<int> out;
  out.reserve(static_cast<std::size_t>(p_));
  std::vector<Node> stack{{whole_box(dims_), 0, p_}};  // depth-first, front child first: O(p)
  while (!stack.empty()) {
    const Node nd = stack.back();
    stack.pop_back();
    if (nd.n == 1) {
      out.push_back(nd.first);
      continue;
    }
    Node lo, hi;
    const KdSplit s = children(nd, lo, hi);
    if (low_side_first(camera, s.axis, static_cast<double>(s.plane))) {
      stack.push_back(hi);  // popped after the whole low subtree
      stack.push_back(lo);
    } else {
      stack.push_back(lo);
      stack.push_back(hi);
    }
  }
  return out;
}

namespace {

class KdOrderMap final : public OrderMap {
 public:
  KdOrderMap(const KdPartition& kd, const Camera& camera) : kd_(kd), camera_(camera) {}
  int size() const override { return kd_.size(); }
  int rank_at(int position) const override { return kd_.rank_at(position, camera_); }
  int position_of(int rank) const override { return kd_.position_of(rank, camera_); }

 private:
  const KdPartition kd_;
  const Camera camera_;
};

}  // namespace

VisibilityOrder KdPartition::order(const Camera& camera) const {
  check_camera(camera, dims_);
  return VisibilityOrder::from_map(std::make_shared<const KdOrderMap>(*this, camera));
}

VisibilityOrder KdPartition::explicit_order(const Camera& camera) const {
  return VisibilityOrder::from_ranks(visibility_order(camera));
}

}  // namespace models
}  // namespace radixk
