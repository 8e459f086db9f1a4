// Camera::screen_footprint, the modeled payload's per-row coverage of a
// projected kd block: it must contain every pixel a render of the block can
// make nonempty (checked with an everywhere-opaque transfer function, so
// every ray that takes a sample in the block is nonempty), lie inside
// screen_box, and be tighter than the box. visible_footprint (footprint.hpp),
// the union of the hulls of the sub-bricks the transfer function may make
// visible, must contain every pixel a render with that transfer function
// lights, for several fields (the supernova, sparse random voxels that only
// trilinear reach can carry across a sub-brick face) and transfer functions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "radixk/models/footprint.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/raster.hpp"
#include "test_camera_params.hpp"

using namespace radixk;
using namespace radixk::models;

namespace {

CameraParams params(Vec3 view, double zoom, Projection proj) {
  return test_support::camera_params({97, 73}, view, zoom, proj);
}

}  // namespace

TEST(Footprint, ContainsEveryRenderedPixelForManyP) {
  const SupernovaParams field;
  const Dims3 d{30, 26, 34};
  // Opaque everywhere: a pixel is nonempty iff its ray takes a sample in the block.
  const TransferFunction opaque({{0.0, 1, 1, 1, 3.0}, {1.0, 1, 1, 1, 3.0}});
  std::uint64_t fp_area = 0, box_area = 0, lit = 0;
  int blocks = 0;
  for (Projection proj : {Projection::orthographic, Projection::perspective})
    for (Vec3 v : {Vec3{0, 0, -1}, Vec3{-0.55, -0.35, -0.76}, Vec3{0.6, 0.5, 0.62}, Vec3{1, 0.01, 0}})
      for (double zoom : kZoomLevels) {
        const Camera cam(params(v, zoom, proj), d);
        const RayCaster rc(cam, opaque, 0.5);
        for (int p : {1, 7, 12, 13, 16}) {  // primes and non-powers of two
          const KdPartition kd(d, p);
          for (int r = 0; r < p; ++r) {
            const VoxelBox b = kd.block(r);
            const Camera::Footprint fp = cam.screen_footprint(b);
            ASSERT_EQ(fp.box, cam.screen_box(b));
            ASSERT_EQ(fp.rows.size(), static_cast<std::size_t>(fp.box.empty() ? 0 : fp.box.y1 - fp.box.y0));
            const Raster<RGBA32F> img = rc.render_raster(sample_supernova(field, d, with_ghost(b, d, 1)), b);
            for (std::int64_t y = 0; y < 73; ++y)
              for (std::int64_t x = 0; x < 97; ++x) {
                if (img.at(x, y).a == 0.0f) continue;
                ++lit;
                ASSERT_TRUE(fp.box.contains(x, y)) << "p " << p << " rank " << r << " pixel " << x << "," << y;
                const auto& row = fp.rows[static_cast<std::size_t>(y - fp.box.y0)];
                ASSERT_TRUE(x >= row.first && x < row.second)
                    << "p " << p << " rank " << r << " pixel " << x << "," << y << " outside row span [" << row.first
                    << ", " << row.second << ") view " << to_string(v) << " zoom " << zoom;
              }
            for (const auto& row : fp.rows) {
              ASSERT_LE(fp.box.x0, row.first);
              ASSERT_LE(row.first, row.second);
              ASSERT_LE(row.second, fp.box.x1);
              fp_area += static_cast<std::uint64_t>(row.second - row.first);
            }
            box_area += fp.box.area();
            ++blocks;
          }
        }
      }
  EXPECT_LT(fp_area, box_area) << "the hull spans should be tighter than the boxes";
  std::printf("[          ] %d blocks: lit pixels %llu, footprint %llu, boxes %llu\n", blocks,
              static_cast<unsigned long long>(lit), static_cast<unsigned long long>(fp_area),
              static_cast<unsigned long long>(box_area));
}

namespace {

// Spans sorted, disjoint, not touching, inside the box, and the box their
// bounding box; inside `outer`.
void check_shape(const RowSpans& fp, const Box& outer) {
  if (fp.box.empty()) {
    ASSERT_TRUE(fp.spans.empty());
    ASSERT_TRUE(fp.row_start.empty());
    return;
  }
  ASSERT_EQ(fp.row_start.size(), static_cast<std::size_t>(fp.box.y1 - fp.box.y0 + 1));
  ASSERT_EQ(fp.row_start.front(), 0u);
  ASSERT_EQ(fp.row_start.back(), fp.spans.size());
  ASSERT_EQ(intersect(fp.box, outer), fp.box);
  std::int64_t x0 = fp.box.x1, x1 = fp.box.x0;
  for (std::size_t r = 0; r + 1 < fp.row_start.size(); ++r) {
    ASSERT_LE(fp.row_start[r], fp.row_start[r + 1]);
    if (r == 0 || r + 2 == fp.row_start.size()) {
      ASSERT_LT(fp.row_start[r], fp.row_start[r + 1]) << "empty end row";
    }
    std::int64_t prev = fp.box.x0 - 1;
    for (std::size_t i = fp.row_start[r]; i < fp.row_start[r + 1]; ++i) {
      ASSERT_LT(prev, fp.spans[i].first);
      ASSERT_LT(fp.spans[i].first, fp.spans[i].second);
      prev = fp.spans[i].second;
      x0 = std::min(x0, fp.spans[i].first);
      x1 = std::max(x1, fp.spans[i].second);
    }
  }
  ASSERT_EQ(x0, fp.box.x0);
  ASSERT_EQ(x1, fp.box.x1);
}

// Sparse random voxels in [0, 1] (most 0): a lit voxel lights only what
// trilinear interpolation carries from it, across sub-brick faces too.
VolumeGrid sparse_grid(const Dims3& d, std::uint64_t seed) {
  VolumeGrid g(d, whole_box(d));
  std::mt19937_64 rng(seed);
  for (float& v : g.values()) v = (rng() % 97 == 0) ? static_cast<float>(0.3 + 0.7 * (rng() % 1000) / 1000.0) : 0.0f;
  return g;
}

}  // namespace

TEST(Footprint, TransferFunctionMayBeOpaque) {
  const TransferFunction sn = supernova_transfer_function();  // sigma 0 for t <= 0.14
  EXPECT_FALSE(sn.may_be_opaque(0.0, 0.0));
  EXPECT_FALSE(sn.may_be_opaque(0.0, 0.139));
  EXPECT_TRUE(sn.may_be_opaque(0.0, 0.1400001));
  EXPECT_TRUE(sn.may_be_opaque(0.5, 0.5));
  EXPECT_TRUE(sn.may_be_opaque(1.5, 2.0));   // held last value
  EXPECT_FALSE(sn.may_be_opaque(-3.0, -1.0));  // held first value, sigma 0
  EXPECT_TRUE(sn.may_be_opaque(std::nan(""), 0.0));
  const TransferFunction shifted = sn.with_range(10.0, 20.0);
  EXPECT_FALSE(shifted.may_be_opaque(10.0, 11.39));
  EXPECT_TRUE(shifted.may_be_opaque(10.0, 11.41));
  // Opaque below, a transparent gap in the middle, opaque above.
  const TransferFunction gap({{0.2, 1, 1, 1, 2.0}, {0.3, 1, 1, 1, 0.0}, {0.6, 1, 1, 1, 0.0}, {0.7, 1, 1, 1, 1.0}});
  EXPECT_TRUE(gap.may_be_opaque(0.0, 0.1));
  EXPECT_TRUE(gap.may_be_opaque(0.29, 0.29));
  EXPECT_FALSE(gap.may_be_opaque(0.31, 0.59));
  EXPECT_TRUE(gap.may_be_opaque(0.31, 0.61));
  EXPECT_TRUE(gap.may_be_opaque(0.9, 5.0));
  // Every value lookup gives sigma > 0 for is reported as possibly opaque.
  for (double v = -0.2; v <= 1.2; v += 0.001) {
    double r, g, b, sigma;
    for (const TransferFunction* tf : {&sn, &gap}) {
      tf->lookup(v, r, g, b, sigma);
      if (sigma > 0.0) {
        ASSERT_TRUE(tf->may_be_opaque(v, v)) << v;
      }
    }
  }
}

TEST(Footprint, HullFootprintIsScreenFootprint) {
  const Dims3 d{30, 26, 34};
  for (Projection proj : {Projection::orthographic, Projection::perspective}) {
    const Camera cam(params({-0.55, -0.35, -0.76}, 1.5, proj), d);
    const KdPartition kd(d, 12);
    for (int r = 0; r < 12; ++r) {
      const VoxelBox b = kd.block(r);
      const Camera::Footprint h = cam.screen_footprint(b);
      const RowSpans fp = hull_footprint(cam, b);
      check_shape(fp, h.box);
      std::uint64_t area = 0;
      for (std::size_t i = 0; i < h.rows.size(); ++i) {
        const std::int64_t y = h.box.y0 + static_cast<std::int64_t>(i);
        area += static_cast<std::uint64_t>(h.rows[i].second - h.rows[i].first);
        for (std::int64_t x = h.box.x0; x < h.box.x1; ++x)
          ASSERT_EQ(fp.contains(x, y), x >= h.rows[i].first && x < h.rows[i].second);
      }
      EXPECT_EQ(fp.area(), area);
    }
  }
}

TEST(Footprint, VisibleFootprintContainsEveryRenderedPixel) {
  const SupernovaParams field;
  const Dims3 d{30, 26, 34};
  const VolumeGrid supernova = sample_supernova(field, d);
  const VolumeGrid sparse = sparse_grid(d, 11);
  const TransferFunction sn = supernova_transfer_function();
  // Opaque only at high values (sparse voxels light only through interpolation
  // between a lit voxel and its neighbours) and opaque at low values (the
  // held first value: empty space is what shows).
  const TransferFunction high({{0.0, 1, 1, 1, 0.0}, {0.5, 1, 1, 1, 0.0}, {1.0, 1, 1, 1, 30.0}});
  const TransferFunction low({{0.0, 1, 1, 1, 5.0}, {0.05, 1, 1, 1, 0.0}, {1.0, 1, 1, 1, 0.0}});
  struct Case {
    const VolumeGrid* grid;
    const TransferFunction* tf;
    const char* name;
  };
  const Case cases[] = {{&supernova, &sn, "supernova"}, {&sparse, &high, "sparse/high"}, {&sparse, &sn, "sparse/sn"},
                        {&supernova, &low, "supernova/low"}};
  std::uint64_t lit = 0, vis_area = 0, hull_area = 0, kept = 0, bricks = 0;
  int blocks = 0;
  for (const Case& c : cases)
    for (Projection proj : {Projection::orthographic, Projection::perspective})
      for (Vec3 v : {Vec3{0, 0, -1}, Vec3{-0.55, -0.35, -0.76}, Vec3{0.6, 0.5, 0.62}})
        for (double zoom : {1.0, 2.0}) {
          const Camera cam(params(v, zoom, proj), d);
          const RayCaster rc(cam, *c.tf, 0.5);
          for (int p : {1, 7, 16})
            for (int brick : {1, 3, 4}) {
              const KdPartition kd(d, p);
              for (int r = 0; r < p; ++r) {
                const VoxelBox b = kd.block(r);
                BrickStats st;
                const RowSpans fp = visible_footprint(cam, *c.tf, *c.grid, b, brick, &st);
                check_shape(fp, cam.screen_box(b));
                const Raster<RGBA32F> img = rc.render_raster(*c.grid, b);
                for (std::int64_t y = 0; y < 73; ++y)
                  for (std::int64_t x = 0; x < 97; ++x) {
                    if (!(img.at(x, y).a > 0.0f)) continue;
                    ++lit;
                    ASSERT_TRUE(fp.contains(x, y)) << c.name << " p " << p << " rank " << r << " brick " << brick
                                                   << " pixel " << x << "," << y << " view " << to_string(v)
                                                   << " zoom " << zoom;
                  }
                vis_area += fp.area();
                hull_area += hull_footprint(cam, b).area();
                kept += st.kept;
                bricks += st.bricks;
                ++blocks;
              }
            }
        }
  EXPECT_LT(vis_area, hull_area) << "dropping transparent sub-bricks should shrink the footprint";
  EXPECT_LT(kept, bricks);
  std::printf("[          ] %d blocks: lit pixels %llu, visible footprint %llu, hull %llu; kept %llu of %llu "
              "sub-bricks\n",
              blocks, static_cast<unsigned long long>(lit), static_cast<unsigned long long>(vis_area),
              static_cast<unsigned long long>(hull_area), static_cast<unsigned long long>(kept),
              static_cast<unsigned long long>(bricks));
}

TEST(Footprint, VisibleFootprintChecksItsInputs) {
  const Dims3 d{16, 16, 16};
  const Camera cam(params({0, 0, -1}, 1.0, Projection::orthographic), d);
  const TransferFunction sn = supernova_transfer_function();
  const VoxelBox b{{{0, 0, 0}}, {{8, 8, 8}}};
  const VolumeGrid tight = sample_supernova(SupernovaParams{}, d, b);  // no ghost layer on the high sides
  EXPECT_THROW(visible_footprint(cam, sn, tight, b), Error);
  const VolumeGrid ok = sample_supernova(SupernovaParams{}, d, with_ghost(b, d, 1));
  EXPECT_THROW(visible_footprint(cam, sn, ok, b, 0), Error);
  EXPECT_NO_THROW(visible_footprint(cam, sn, ok, b));
  // All transparent: no footprint at all.
  const VolumeGrid zero(d, with_ghost(b, d, 1));
  const RowSpans none = visible_footprint(cam, sn, zero, b);
  EXPECT_TRUE(none.box.empty());
  EXPECT_EQ(none.area(), 0u);
}
