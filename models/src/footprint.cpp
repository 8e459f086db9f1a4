#include "radixk/models/footprint.hpp"

#include <algorithm>
#include <string>

namespace radixk {
namespace models {

namespace {

struct RowSpan {
  std::int64_t y, x0, x1;
};

// Sorts and merges spans (clipped to `clip`) into RowSpans; O(spans log spans
// per row + rows of clip).
RowSpans build(std::vector<RowSpan>& raw, const Box& clip) {
  RowSpans out;
  if (clip.empty()) return out;
  const std::size_t rows = static_cast<std::size_t>(clip.y1 - clip.y0);
  std::vector<std::size_t> start(rows + 1, 0);
  std::size_t n = 0;
  for (RowSpan& s : raw) {
    s.x0 = std::max(s.x0, clip.x0);
    s.x1 = std::min(s.x1, clip.x1);
    if (s.y < clip.y0 || s.y >= clip.y1 || s.x0 >= s.x1) continue;
    raw[n++] = s;
    ++start[static_cast<std::size_t>(s.y - clip.y0) + 1];
  }
  raw.resize(n);
  for (std::size_t i = 0; i < rows; ++i) start[i + 1] += start[i];
  std::vector<std::pair<std::int64_t, std::int64_t>> sorted(n);
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (const RowSpan& s : raw) sorted[fill[static_cast<std::size_t>(s.y - clip.y0)]++] = {s.x0, s.x1};
  }
  std::vector<RowSpan>().swap(raw);
  // Merge each row in place (the merged spans of a row never outgrow it).
  std::size_t w = 0;
  std::int64_t y_lo = -1, y_hi = -1, x_lo = clip.x1, x_hi = clip.x0;
  std::vector<std::size_t> merged_start(rows + 1, 0);
  for (std::size_t r = 0; r < rows; ++r) {
    merged_start[r] = w;
    const auto b = sorted.begin() + static_cast<std::ptrdiff_t>(start[r]);
    const auto e = sorted.begin() + static_cast<std::ptrdiff_t>(start[r + 1]);
    if (b == e) continue;
    std::sort(b, e);
    std::pair<std::int64_t, std::int64_t> cur = *b;
    for (auto it = b + 1; it != e; ++it) {
      if (it->first <= cur.second) {
        cur.second = std::max(cur.second, it->second);
      } else {
        sorted[w++] = cur;
        cur = *it;
      }
    }
    sorted[w++] = cur;
    const std::int64_t y = clip.y0 + static_cast<std::int64_t>(r);
    if (y_lo < 0) y_lo = y;
    y_hi = y + 1;
    x_lo = std::min(x_lo, sorted[merged_start[r]].first);
    x_hi = std::max(x_hi, sorted[w - 1].second);
  }
  merged_start[rows] = w;
  if (w == 0) return out;
  sorted.resize(w);
  sorted.shrink_to_fit();
  out.box = Box{x_lo, y_lo, x_hi, y_hi};
  const std::size_t r0 = static_cast<std::size_t>(y_lo - clip.y0), r1 = static_cast<std::size_t>(y_hi - clip.y0);
  out.row_start.assign(merged_start.begin() + static_cast<std::ptrdiff_t>(r0),
                       merged_start.begin() + static_cast<std::ptrdiff_t>(r1) + 1);
  const std::size_t base = out.row_start.front();
  for (std::size_t& s : out.row_start) s -= base;
  if (base != 0) sorted.erase(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(base));
  out.spans = std::move(sorted);
  return out;
}

void append_hull(const Camera& camera, const VoxelBox& box, std::vector<RowSpan>& raw) {
  const Camera::Footprint fp = camera.screen_footprint(box);
  for (std::size_t i = 0; i < fp.rows.size(); ++i)
    if (fp.rows[i].first < fp.rows[i].second)
      raw.push_back({fp.box.y0 + static_cast<std::int64_t>(i), fp.rows[i].first, fp.rows[i].second});
}

}  // namespace

std::uint64_t RowSpans::area() const {
  std::uint64_t a = 0;
  for (const auto& s : spans) a += static_cast<std::uint64_t>(s.second - s.first);
  return a;
}

bool RowSpans::contains(std::int64_t x, std::int64_t y) const {
  if (!box.contains(x, y)) return false;
  const std::size_t r = static_cast<std::size_t>(y - box.y0);
  const auto b = spans.begin() + static_cast<std::ptrdiff_t>(row_start[r]);
  const auto e = spans.begin() + static_cast<std::ptrdiff_t>(row_start[r + 1]);
  // The first span ending after x.
  const auto it = std::upper_bound(b, e, x, [](std::int64_t v, const std::pair<std::int64_t, std::int64_t>& s) {
    return v < s.second;
  });
  return it != e && it->first <= x;
}

RowSpans hull_footprint(const Camera& camera, const VoxelBox& block) {
  std::vector<RowSpan> raw;
  append_hull(camera, block, raw);
  return build(raw, camera.screen_box(block));
}

RowSpans visible_footprint(const Camera& camera, const TransferFunction& tf, const VolumeGrid& data,
                           const VoxelBox& block, int brick, BrickStats* stats) {
  const Dims3& dims = camera.dims();
  if (brick < 1) throw Error("visible_footprint: sub-brick edge " + std::to_string(brick) + " must be >= 1 voxel");
  if (data.dims() != dims)
    throw Error("visible_footprint: data of a " + to_string(data.dims()) + " volume, camera made for " +
                to_string(dims));
  if (block.empty()) throw Error("visible_footprint: block " + to_string(block) + " is empty");
  const VoxelBox need = with_ghost(block, dims, 1);
  for (int a = 0; a < 3; ++a) {
    const auto i = static_cast<std::size_t>(a);
    if (block.lo[i] < 0 || block.hi[i] > dims[a])
      throw Error("visible_footprint: block " + to_string(block) + " is not inside the " + to_string(dims) +
                  " volume");
    if (data.stored().lo[i] > need.lo[i] || data.stored().hi[i] < need.hi[i])
      throw Error("visible_footprint: data stores " + to_string(data.stored()) + " but block " + to_string(block) +
                  " needs " + to_string(need) + " (the block with one ghost voxel per side)");
  }
  const std::int64_t B = brick;
  std::int64_t nb[3];
  for (int a = 0; a < 3; ++a) nb[a] = (block.extent(a) + B - 1) / B;
  auto brick_box = [&](std::int64_t bx, std::int64_t by, std::int64_t bz) {
    VoxelBox s;
    const std::int64_t b[3] = {bx, by, bz};
    for (int a = 0; a < 3; ++a) {
      const auto i = static_cast<std::size_t>(a);
      s.lo[i] = block.lo[i] + b[a] * B;
      s.hi[i] = std::min(block.hi[i], s.lo[i] + B);
    }
    return s;
  };
  BrickStats st;
  std::vector<RowSpan> raw;
  std::vector<char> keep(static_cast<std::size_t>(nb[0]));
  for (std::int64_t bz = 0; bz < nb[2]; ++bz)
    for (std::int64_t by = 0; by < nb[1]; ++by) {
      for (std::int64_t bx = 0; bx < nb[0]; ++bx) {
        const VoxelBox g = with_ghost(brick_box(bx, by, bz), dims, 1);
        float vmin = data.at(g.lo[0], g.lo[1], g.lo[2]), vmax = vmin;
        for (std::int64_t k = g.lo[2]; k < g.hi[2]; ++k)
          for (std::int64_t j = g.lo[1]; j < g.hi[1]; ++j)
            for (std::int64_t i = g.lo[0]; i < g.hi[0]; ++i) {
              const float v = data.at(i, j, k);
              vmin = std::min(vmin, v);
              vmax = std::max(vmax, v);
            }
        keep[static_cast<std::size_t>(bx)] = tf.may_be_opaque(vmin, vmax) ? 1 : 0;
        ++st.bricks;
        st.kept += keep[static_cast<std::size_t>(bx)] ? 1u : 0u;
      }
      // Kept neighbours along x as one box: its projection is the union of theirs.
      for (std::int64_t bx = 0; bx < nb[0];) {
        if (!keep[static_cast<std::size_t>(bx)]) {
          ++bx;
          continue;
        }
        std::int64_t end = bx + 1;
        while (end < nb[0] && keep[static_cast<std::size_t>(end)]) ++end;
        VoxelBox run = brick_box(bx, by, bz);
        run.hi[0] = brick_box(end - 1, by, bz).hi[0];
        append_hull(camera, run, raw);
        ++st.boxes;
        bx = end;
      }
    }
  if (stats) *stats = st;
  return build(raw, camera.screen_box(block));
}

}  // namespace models
}  // namespace radixk
