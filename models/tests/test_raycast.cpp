// The block ray caster: distributed rendering (each rank its block, encoded
// over its screen box, composited with composite_in_order in the kd
// visibility order) equals the single-pass serial render; transfer
// functions; determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "radixk/composite.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/raster.hpp"
#include "test_camera_params.hpp"

using namespace radixk;
using namespace radixk::models;

namespace {

/// Per-channel tolerance for distributed vs single pass: each block's
/// segment is summed in double and rounded to float (half an ulp, < 6e-8 on
/// values <= 1), and each over in float adds a few ulps; a ray crosses at
/// most a handful of blocks. So a few 1e-7 at worst; 2e-6 leaves room
/// without hiding a missing or doubled sample (those change a pixel by
/// ~1e-2).
constexpr double kTolerance = 2e-6;

double max_diff(const Raster<RGBA32F>& a, const Raster<RGBA32F>& b) {
  double e = 0;
  for (std::size_t i = 0; i < a.size().pixels(); ++i) {
    const auto& x = a.data()[i];
    const auto& y = b.data()[i];
    e = std::max({e, std::fabs(double(x.r) - y.r), std::fabs(double(x.g) - y.g), std::fabs(double(x.b) - y.b),
                  std::fabs(double(x.a) - y.a)});
  }
  return e;
}

double nonempty_fraction(const Raster<RGBA32F>& a) {
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < a.size().pixels(); ++i) n += a.data()[i].a > 0;
  return static_cast<double>(n) / a.size().pixels();
}

struct Distributed {
  Raster<RGBA32F> image;
  std::vector<Box> boxes;
  std::vector<std::uint64_t> npixels;
};

Distributed render_distributed(const SupernovaParams& field, const Dims3& d, const RayCaster& rc, int p) {
  const KdPartition kd(d, p);
  std::vector<EncodedImage<RGBA32F>> imgs(static_cast<std::size_t>(p));
  Distributed out;
  for (int r = 0; r < p; ++r) {
    const VoxelBox b = kd.block(r);
    const VolumeGrid data = sample_supernova(field, d, with_ghost(b, d, 1));  // only its own block
    out.boxes.push_back(rc.render_block(data, b, imgs[static_cast<std::size_t>(r)]));
    out.npixels.push_back(imgs[static_cast<std::size_t>(r)].npixels());
  }
  std::vector<EncodedView<RGBA32F>> views;
  for (const auto& im : imgs) views.push_back(im.view());
  EncodedImage<RGBA32F> result;
  CompositeScratch<RGBA32F> scratch;
  composite_in_order(views, kd.visibility_order(rc.camera()), result, scratch);
  out.image = decode(result.view());
  return out;
}

CameraParams camera_params(Vec3 view, double zoom, Projection proj = Projection::orthographic) {
  return test_support::camera_params({88, 72}, view, zoom, proj);
}

}  // namespace

TEST(RayCaster, DistributedEqualsSerialSinglePass) {
  const SupernovaParams field;
  const Dims3 d{36, 32, 40};
  const VolumeGrid whole = sample_supernova(field, d);
  const TransferFunction tf = supernova_transfer_function();
  double worst = 0;
  int cases = 0;
  for (Vec3 v : {Vec3{0, 0, -1}, Vec3{1, 0, 0}, Vec3{0, -1, 0}, Vec3{-0.55, -0.35, -0.76}, Vec3{0.6, 0.5, 0.62}})
    for (double zoom : kZoomLevels) {
      const Camera cam(camera_params(v, zoom), d);
      const RayCaster rc(cam, tf, 0.5);
      const Raster<RGBA32F> serial = rc.render_serial(whole);
      const double frac = nonempty_fraction(serial);
      EXPECT_GT(frac, 0.05) << "the shock should be visible";
      EXPECT_LT(frac, 0.9) << "much of the screen should be empty";
      for (int p : {1, 2, 3, 7, 8, 12}) {
        const Distributed dist = render_distributed(field, d, rc, p);
        const double e = max_diff(serial, dist.image);
        worst = std::max(worst, e);
        ++cases;
        EXPECT_LE(e, kTolerance) << "p " << p << " view " << to_string(v) << " zoom " << zoom;
        if (p == 1) {
          EXPECT_EQ(e, 0.0) << "one block is the single pass itself";
        }
      }
    }
  EXPECT_EQ(cases, 90);
  std::printf("[          ] worst distributed-vs-serial difference over %d cases: %.3g\n", cases, worst);
}

TEST(RayCaster, DistributedEqualsSerialPerspectiveAndOtherSteps) {
  const SupernovaParams field;
  const Dims3 d{30, 30, 30};
  const VolumeGrid whole = sample_supernova(field, d);
  for (double step : {0.37, 1.0})
    for (Vec3 v : {Vec3{0.2, -0.4, -0.9}, Vec3{-1, 0.3, 0.1}}) {
      const Camera cam(camera_params(v, 1.5, Projection::perspective), d);
      const RayCaster rc(cam, supernova_transfer_function(), step);
      const Raster<RGBA32F> serial = rc.render_serial(whole);
      EXPECT_GT(nonempty_fraction(serial), 0.05);
      for (int p : {2, 5, 12}) {
        const Distributed dist = render_distributed(field, d, rc, p);
        EXPECT_LE(max_diff(serial, dist.image), kTolerance) << "p " << p << " step " << step;
      }
    }
}

TEST(RayCaster, WrongOrderIsDetectable) {
  // The test above would catch a broken order: compositing in reverse
  // visibility order gives a clearly different picture.
  const SupernovaParams field;
  const Dims3 d{32, 32, 32};
  const Camera cam(camera_params({0.3, -0.2, -0.93}, 1.5), d);
  const RayCaster rc(cam, supernova_transfer_function(), 0.5);
  const KdPartition kd(d, 8);
  std::vector<EncodedImage<RGBA32F>> imgs(8);
  for (int r = 0; r < 8; ++r) {
    const VoxelBox b = kd.block(r);
    rc.render_block(sample_supernova(field, d, with_ghost(b, d, 1)), b, imgs[static_cast<std::size_t>(r)]);
  }
  std::vector<EncodedView<RGBA32F>> views;
  for (const auto& im : imgs) views.push_back(im.view());
  std::vector<int> order = kd.visibility_order(cam);
  std::reverse(order.begin(), order.end());
  EncodedImage<RGBA32F> result;
  CompositeScratch<RGBA32F> scratch;
  composite_in_order(views, order, result, scratch);
  EXPECT_GT(max_diff(rc.render_serial(sample_supernova(field, d)), decode(result.view())), 1e-2);
}

TEST(RayCaster, BlockImagesStayInsideTheirScreenBoxes) {
  const SupernovaParams field;
  const Dims3 d{32, 32, 32};
  const Camera cam(camera_params({-0.55, -0.35, -0.76}, 2.0), d);
  const RayCaster rc(cam, supernova_transfer_function(), 0.5);
  const KdPartition kd(d, 12);
  for (int r = 0; r < 12; ++r) {
    const VoxelBox b = kd.block(r);
    const VolumeGrid data = sample_supernova(field, d, with_ghost(b, d, 1));
    EncodedImage<RGBA32F> enc;
    const Box box = rc.render_block(data, b, enc);
    EXPECT_EQ(box, cam.screen_box(b));
    // Memory ~ the box: the pixel buffer never holds more than the box.
    EXPECT_LE(enc.npixels(), box.area());
    // The same block rendered over the whole image has no pixel outside the box.
    const Raster<RGBA32F> full = rc.render_raster(data, b);
    const Raster<RGBA32F> dec = decode(enc.view());
    for (std::int64_t y = 0; y < 72; ++y)
      for (std::int64_t x = 0; x < 88; ++x) {
        if (!box.contains(x, y)) {
          ASSERT_EQ(full.at(x, y).a, 0.0f) << x << "," << y;
        }
        ASSERT_EQ(dec.at(x, y), full.at(x, y)) << x << "," << y;
      }
  }
}

TEST(RayCaster, DeterministicAndNeedsGhostData) {
  const SupernovaParams field;
  const Dims3 d{24, 24, 24};
  const Camera cam(camera_params({0.1, 0.2, -1}, 1.0), d);
  const RayCaster rc(cam, supernova_transfer_function(), 0.5);
  const VolumeGrid whole = sample_supernova(field, d);
  const Raster<RGBA32F> a = rc.render_serial(whole), b = rc.render_serial(sample_supernova(field, d));
  EXPECT_EQ(max_diff(a, b), 0.0);
  const KdPartition kd(d, 4);
  const VoxelBox blk = kd.block(1);
  // Data without the ghost layer is refused, with the box it needs.
  const VolumeGrid no_ghost = sample_supernova(field, d, blk);
  EncodedImage<RGBA32F> enc;
  ASSERT_NE(with_ghost(blk, d, 1), blk);
  EXPECT_THROW(rc.render_block(no_ghost, blk, enc), Error);
  EXPECT_THROW(RayCaster(cam, supernova_transfer_function(), 0.0), Error);
  EXPECT_THROW(RayCaster(cam, supernova_transfer_function(), std::nan("")), Error);
  // A camera for other dims is refused.
  const Camera other(camera_params({0, 0, -1}, 1.0), Dims3{10, 10, 10});
  EXPECT_THROW(kd.visibility_order(other), Error);
  EXPECT_THROW(RayCaster(other, supernova_transfer_function(), 0.5).render_block(whole, blk, enc), Error);
}

TEST(TransferFunction, LookupValidationAndEmptySpace) {
  const TransferFunction tf({{0.0, 0, 0, 0, 0}, {0.2, 0, 0, 1, 0}, {0.6, 1, 0.5, 0, 4}, {1.0, 1, 1, 1, 8}}, 10, 20);
  double r, g, b, s;
  tf.lookup(11.0, r, g, b, s);  // t = 0.1: between two sigma-0 points
  EXPECT_EQ(s, 0.0);
  tf.lookup(14.0, r, g, b, s);  // t = 0.4: half way from point 1 to 2
  EXPECT_NEAR(s, 2.0, 1e-12);
  EXPECT_NEAR(r, 0.5, 1e-12);
  EXPECT_NEAR(b, 0.5, 1e-12);
  tf.lookup(100.0, r, g, b, s);  // clamps to the last point
  EXPECT_EQ(s, 8.0);
  tf.lookup(-5.0, r, g, b, s);
  EXPECT_EQ(s, 0.0);
  EXPECT_THROW(TransferFunction({{0.0, 0, 0, 0, 0}}), Error);
  EXPECT_THROW(TransferFunction({{0.5, 0, 0, 0, 0}, {0.5, 0, 0, 0, 0}}), Error);
  EXPECT_THROW(TransferFunction({{0.0, 0, 0, 2, 0}, {1.0, 0, 0, 0, 0}}), Error);
  EXPECT_THROW(TransferFunction({{0.0, 0, 0, 0, -1}, {1.0, 0, 0, 0, 0}}), Error);
  EXPECT_THROW(TransferFunction({{0.0, 0, 0, 0, 0}, {1.0, 0, 0, 0, 0}}, 1, 1), Error);
  // The supernova function leaves the upstream flow (values < 0.14) empty.
  const TransferFunction sn = supernova_transfer_function();
  for (double v : {0.0, 0.05, 0.1, 0.139}) {
    sn.lookup(v, r, g, b, s);
    EXPECT_EQ(s, 0.0) << v;
  }
  sn.lookup(0.6, r, g, b, s);
  EXPECT_GT(s, 0.0);
}
