// kd partition for any p, screen-space boxes of blocks, and the kd
// visibility order (checked independently by walking rays through blocks).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "radixk/models/camera.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "test_camera_params.hpp"

using namespace radixk;
using namespace radixk::models;

namespace {

// Every voxel is in exactly one block; every block is nonempty and inside.
void expect_tiles(const Dims3& d, int p) {
  const KdPartition kd(d, p);
  const std::vector<VoxelBox> blocks = kd.blocks();
  ASSERT_EQ(blocks.size(), static_cast<std::size_t>(p));
  std::vector<int> cover(static_cast<std::size_t>(d.voxels()), -1);
  std::uint64_t vmin = UINT64_MAX, vmax = 0;
  for (int r = 0; r < p; ++r) {
    const VoxelBox& b = blocks[static_cast<std::size_t>(r)];
    ASSERT_FALSE(b.empty()) << "p " << p << " rank " << r;
    for (int a = 0; a < 3; ++a) {
      ASSERT_GE(b.lo[static_cast<std::size_t>(a)], 0);
      ASSERT_LE(b.hi[static_cast<std::size_t>(a)], d[a]);
    }
    vmin = std::min(vmin, b.voxels());
    vmax = std::max(vmax, b.voxels());
    for (std::int64_t k = b.lo[2]; k < b.hi[2]; ++k)
      for (std::int64_t j = b.lo[1]; j < b.hi[1]; ++j)
        for (std::int64_t i = b.lo[0]; i < b.hi[0]; ++i) {
          int& c = cover[static_cast<std::size_t>(i + d.nx * (j + d.ny * k))];
          ASSERT_EQ(c, -1) << "p " << p << ": voxel in blocks " << c << " and " << r;
          c = r;
        }
  }
  for (int c : cover) ASSERT_NE(c, -1) << "p " << p << ": a voxel is in no block";
  // Proportional splits keep blocks alike when there are many voxels per rank.
  if (d.voxels() / static_cast<std::uint64_t>(p) >= 512) {
    EXPECT_LE(static_cast<double>(vmax) / vmin, 1.6) << "p " << p;
  }
  // block(rank) agrees with blocks().
  for (int r = 0; r < p; r += std::max(1, p / 17)) EXPECT_EQ(kd.block(r), blocks[static_cast<std::size_t>(r)]);
}

Camera make_camera(const Dims3& d, Vec3 view, double zoom = 1.0, Projection proj = Projection::orthographic,
                   ImageSize img = {96, 80}) {
  return Camera(test_support::camera_params(img, view, zoom, proj, 2.2, {0, 0, 1}), d);
}

int block_of(const std::vector<VoxelBox>& blocks, double x, double y, double z) {
  for (std::size_t r = 0; r < blocks.size(); ++r) {
    const VoxelBox& b = blocks[r];
    if (x >= b.lo[0] && x < b.hi[0] && y >= b.lo[1] && y < b.hi[1] && z >= b.lo[2] && z < b.hi[2])
      return static_cast<int>(r);
  }
  return -1;
}

}  // namespace

TEST(KdPartition, TilesTheVolumeForEveryPUpTo70) {
  for (int p = 1; p <= 70; ++p) {
    expect_tiles(Dims3{37, 29, 23}, p);
    expect_tiles(Dims3{16, 16, 16}, p);
  }
}

TEST(KdPartition, TilesForLargeAndAwkwardP) {
  for (int p : {127, 509, 1000, 4093, 8191, 32768}) expect_tiles(Dims3{64, 64, 64}, p);
  // As many ranks as voxels: every block is one voxel.
  expect_tiles(Dims3{3, 3, 1}, 9);
  expect_tiles(Dims3{3, 3, 1}, 8);
  expect_tiles(Dims3{5, 2, 1}, 7);
  expect_tiles(Dims3{1, 1, 1}, 1);
  EXPECT_THROW(KdPartition(Dims3{2, 2, 2}, 9), Error);
  EXPECT_THROW(KdPartition(Dims3{2, 2, 2}, 0), Error);
  EXPECT_THROW(KdPartition(Dims3{64, 64, 64}, 8).block(8), Error);
}

TEST(KdPartition, SplitsTheLongestAxisWithProportionalCounts) {
  const KdPartition kd(Dims3{100, 40, 30}, 7);
  const std::vector<KdSplit> path = kd.path(0);
  ASSERT_FALSE(path.empty());
  EXPECT_EQ(path[0].axis, 0);
  EXPECT_EQ(path[0].low_count, 3);
  EXPECT_EQ(path[0].high_count, 4);
  EXPECT_EQ(path[0].plane, 43);  // round(100 * 3 / 7)
  // Depth is ceil(log2 p) at most.
  for (int r = 0; r < 7; ++r) EXPECT_LE(kd.path(r).size(), 3u);
}

TEST(VisibilityOrder, IsAPermutationAndMatchesPositionOfAndRankAt) {
  const Dims3 d{40, 36, 30};
  for (int p : {1, 2, 3, 7, 8, 12, 61}) {
    const KdPartition kd(d, p);
    for (Vec3 v : {Vec3{1, 0, 0}, Vec3{0, -1, 0}, Vec3{0.3, -0.5, 0.8}, Vec3{-0.7, 0.2, -0.4}})
      for (Projection proj : {Projection::orthographic, Projection::perspective}) {
        const Camera cam = make_camera(d, v, 1.0, proj);
        const std::vector<int> order = kd.visibility_order(cam);
        std::vector<int> sorted = order;
        std::sort(sorted.begin(), sorted.end());
        std::vector<int> iota(static_cast<std::size_t>(p));
        std::iota(iota.begin(), iota.end(), 0);
        ASSERT_EQ(sorted, iota);
        for (int pos = 0; pos < p; ++pos) {
          EXPECT_EQ(kd.rank_at(pos, cam), order[static_cast<std::size_t>(pos)]);
          EXPECT_EQ(kd.position_of(order[static_cast<std::size_t>(pos)], cam), pos);
        }
        const VisibilityOrder vo = kd.order(cam), ve = kd.explicit_order(cam);
        EXPECT_EQ(vo.kind(), VisibilityOrder::Kind::computed);
        EXPECT_EQ(ve.kind(), VisibilityOrder::Kind::explicit_list);
        ASSERT_EQ(vo.size(), p);
        ASSERT_EQ(ve.size(), p);
        for (int pos = 0; pos < p; ++pos) {
          const int r = order[static_cast<std::size_t>(pos)];
          EXPECT_EQ(vo.rank_at(pos), r);
          EXPECT_EQ(ve.rank_at(pos), r);
          EXPECT_EQ(vo.position_of(r), pos);
          EXPECT_EQ(ve.position_of(r), pos);
        }
        EXPECT_THROW(vo.rank_at(p), Error);
        EXPECT_THROW(vo.position_of(-1), Error);
      }
  }
}

TEST(VisibilityOrder, AxisAlignedViewsPutNearerBlocksFirst) {
  const Dims3 d{30, 34, 38};
  for (int p : {2, 5, 8, 12, 27}) {
    const KdPartition kd(d, p);
    const std::vector<VoxelBox> blocks = kd.blocks();
    for (int axis = 0; axis < 3; ++axis)
      for (double sign : {1.0, -1.0}) {
        Vec3 v{0, 0, 0};
        (axis == 0 ? v.x : axis == 1 ? v.y : v.z) = sign;
        const Camera cam = make_camera(d, v);
        const std::vector<int> order = kd.visibility_order(cam);
        std::vector<int> pos(static_cast<std::size_t>(p));
        for (int i = 0; i < p; ++i) pos[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = i;
        // Blocks whose footprints across the view axis overlap: the one nearer
        // the camera (smaller coordinate when looking along +axis) first.
        for (int a = 0; a < p; ++a)
          for (int b = 0; b < p; ++b) {
            const VoxelBox& A = blocks[static_cast<std::size_t>(a)];
            const VoxelBox& B = blocks[static_cast<std::size_t>(b)];
            bool overlap = true;
            for (int o = 0; o < 3; ++o)
              if (o != axis)
                overlap = overlap && A.lo[static_cast<std::size_t>(o)] < B.hi[static_cast<std::size_t>(o)] &&
                          B.lo[static_cast<std::size_t>(o)] < A.hi[static_cast<std::size_t>(o)];
            const auto ax = static_cast<std::size_t>(axis);
            const bool a_nearer = sign > 0 ? A.hi[ax] <= B.lo[ax] : A.lo[ax] >= B.hi[ax];
            if (overlap && a_nearer) {
              EXPECT_LT(pos[static_cast<std::size_t>(a)], pos[static_cast<std::size_t>(b)])
                  << "p " << p << " axis " << axis << " sign " << sign << " blocks " << a << ", " << b;
            }
          }
      }
  }
}

TEST(VisibilityOrder, RaysMeetBlocksInOrder) {
  // Independent check: walk many rays through the volume in small steps,
  // find the block at each point by brute force, and require the blocks'
  // positions in the order to never decrease along the ray.
  const Dims3 d{32, 28, 36};
  for (int p : {3, 7, 12, 40}) {
    const KdPartition kd(d, p);
    const std::vector<VoxelBox> blocks = kd.blocks();
    for (Vec3 v : {Vec3{0.31, -0.52, 0.79}, Vec3{-0.9, 0.1, 0.42}, Vec3{0.05, 0.99, -0.1}, Vec3{-1, -1, -1}})
      for (Projection proj : {Projection::orthographic, Projection::perspective}) {
        const Camera cam = make_camera(d, v, 1.3, proj, {40, 40});
        const std::vector<int> order = kd.visibility_order(cam);
        std::vector<int> pos(static_cast<std::size_t>(p));
        for (int i = 0; i < p; ++i) pos[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = i;
        int rays_crossing = 0;
        for (std::int64_t py = 0; py < 40; py += 3)
          for (std::int64_t px = 0; px < 40; px += 3) {
            const Ray ray = cam.ray(px, py);
            int last = -1, seen = 0;
            for (double t = 0; t < 4 * 40.0; t += 0.25) {
              const Vec3 q = ray.origin + t * ray.dir;
              const int b = block_of(blocks, q.x, q.y, q.z);
              if (b < 0) continue;
              const int ps = pos[static_cast<std::size_t>(b)];
              ASSERT_GE(ps, last) << "p " << p << " pixel " << px << "," << py;
              if (ps != last) ++seen;
              last = ps;
            }
            rays_crossing += seen > 1;
          }
        EXPECT_GT(rays_crossing, 5) << "p " << p;
      }
  }
}

TEST(ScreenBox, InsideTheImageAndHalfOpen) {
  const Dims3 d{48, 40, 44};
  for (double zoom : kZoomLevels)
    for (Projection proj : {Projection::orthographic, Projection::perspective}) {
      const Camera cam = make_camera(d, {0.4, -0.3, -0.85}, zoom, proj, {120, 90});
      const KdPartition kd(d, 37);
      for (const VoxelBox& b : kd.blocks()) {
        const Box s = cam.screen_box(b);
        EXPECT_NO_THROW(validate_boxes({s}, cam.image()));
      }
      // At zoom 1 the whole volume fits.
      if (zoom == 1.0 && proj == Projection::orthographic) {
        const Box all = cam.screen_box(whole_box(d));
        EXPECT_GT(all.x0, 0);
        EXPECT_GT(all.y0, 0);
        EXPECT_LT(all.x1, 120);
        EXPECT_LT(all.y1, 90);
      }
    }
  // A block far outside the view at high zoom is off screen (empty box).
  CameraParams cp;
  cp.image = {64, 64};
  cp.view = {0, 0, -1};
  cp.zoom = 4.0;
  const Camera cam(cp, Dims3{64, 64, 64});
  EXPECT_TRUE(cam.screen_box(VoxelBox{{{0, 0, 0}}, {{4, 4, 64}}}).empty());
}

TEST(ScreenBox, ContainsEveryRenderedPixelAndIsTight) {
  // A dense constant field: every ray through a block picks up opacity, so
  // the rendered footprint is the block's projection; the box must contain
  // it and be at most about a pixel larger per side.
  const Dims3 d{30, 26, 34};
  VolumeGrid dense(d, whole_box(d));
  std::fill(dense.values().begin(), dense.values().end(), 0.5f);
  const TransferFunction tf({{0.0, 1, 1, 1, 3.0}, {1.0, 1, 1, 1, 3.0}});
  for (Vec3 v : {Vec3{0, 0, -1}, Vec3{0.3, -0.5, 0.81}, Vec3{-0.77, 0.2, -0.6}})
    for (double zoom : kZoomLevels)
      for (Projection proj : {Projection::orthographic, Projection::perspective}) {
        const Camera cam = make_camera(d, v, zoom, proj, {72, 64});
        const RayCaster rc(cam, tf, 0.5);
        const KdPartition kd(d, 7);
        for (int r = 0; r < 7; ++r) {
          const VoxelBox b = kd.block(r);
          const Box s = cam.screen_box(b);
          const Raster<RGBA32F> img = rc.render_raster(dense, b);
          Box tight{72, 64, 0, 0};
          for (std::int64_t y = 0; y < 64; ++y)
            for (std::int64_t x = 0; x < 72; ++x)
              if (img.at(x, y).a > 0) {
                ASSERT_TRUE(s.contains(x, y)) << "pixel " << x << "," << y << " outside " << to_string(s);
                tight = {std::min(tight.x0, x), std::min(tight.y0, y), std::max(tight.x1, x + 1),
                         std::max(tight.y1, y + 1)};
              }
          if (tight.empty()) continue;
          EXPECT_LE(tight.x0 - s.x0, 2);
          EXPECT_LE(tight.y0 - s.y0, 2);
          EXPECT_LE(s.x1 - tight.x1, 2);
          EXPECT_LE(s.y1 - tight.y1, 2);
        }
      }
}

TEST(Camera, ValidatesAndDocumentsZoom) {
  const Dims3 d{64, 64, 64};
  CameraParams cp;
  cp.view = {0, 0, 0};
  EXPECT_THROW(Camera(cp, d), Error);
  cp.view = {0, 1, 0};
  cp.up = {0, 2, 0};
  EXPECT_THROW(Camera(cp, d), Error);
  cp.up = {1, 0, 0};
  cp.zoom = 0;
  EXPECT_THROW(Camera(cp, d), Error);
  cp.zoom = 1.5;
  cp.projection = Projection::perspective;
  cp.distance = 1.0;
  EXPECT_THROW(Camera(cp, d), Error);
  // Zoom scales the projected size linearly.
  CameraParams a;
  a.image = {400, 400};
  a.view = {0, 0, -1};
  const Box b1 = Camera(a, d).screen_box(whole_box(d));
  a.zoom = 1.5;
  const Box b2 = Camera(a, d).screen_box(whole_box(d));
  EXPECT_NEAR(static_cast<double>(b2.width()) / b1.width(), 1.5, 0.02);
  a.zoom = 2.0;  // 462 pixels wide: clipped to the image
  EXPECT_EQ(Camera(a, d).screen_box(whole_box(d)), (Box{0, 0, 400, 400}));
  // Zoom 1: the bounding sphere (diameter = diagonal) fits the shorter side,
  // so a cube seen face-on covers 1 / sqrt(3) of it.
  EXPECT_NEAR(b1.width() / 400.0, 1.0 / std::sqrt(3.0), 0.01);
  EXPECT_EQ(kZoomLevels[1], 1.5);
}
