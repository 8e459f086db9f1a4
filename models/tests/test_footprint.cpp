// Camera::screen_footprint, the modeled payload's per-row coverage of a
// projected kd block: it must contain every pixel a render of the block can
// make nonempty (checked with an everywhere-opaque transfer function, so
// every ray that takes a sample in the block is nonempty), lie inside
// screen_box, and be tighter than the box.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/raster.hpp"

using namespace radixk;
using namespace radixk::models;

namespace {

CameraParams params(Vec3 view, double zoom, Projection proj) {
  CameraParams cp;
  cp.image = {97, 73};
  cp.view = view;
  cp.up = std::fabs(view.y) > 0.9 * std::sqrt(dot(view, view)) ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  cp.zoom = zoom;
  cp.projection = proj;
  cp.distance = 2.5;
  return cp;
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
