// Software ray caster for the volume-rendering workload: each rank renders
// only its own block (rays clipped to the block), emission-absorption with a
// transfer function, no early ray termination (as in the paper), straight
// into an encoded image over the block's screen box. Target radixk::models.
//
// Samples lie on a global lattice along each ray: sample k of the ray of
// pixel (px, py) is at q_k = origin + (k * step) * dir (Camera::ray), the
// same bits on every rank. A rank takes exactly the samples whose q_k lies
// in its block's half-open box [lo, hi); since the blocks tile the volume,
// every sample of the single-pass (whole-volume) render is taken by exactly
// one block, and the value there is the same bits (trilinear interpolation
// of the same voxels, volume.hpp). Along a ray the computed positions are
// monotone in k, so each block's samples are one contiguous run of k, met
// in the kd visibility order.
//
// Compositing convention (premultiplied, front to back, in double):
//   alpha_k = 1 - exp(-sigma(v_k) * step * 2 / max(nx, ny, nz))
//   C += (1 - A) * alpha_k * colour(v_k);   A += (1 - A) * alpha_k
// The optical length is measured in normalised units (the volume's longest
// side is 2), so images look alike at any resolution. Each block's segment
// is accumulated from zero and rounded to float; composited front to back
// with the over operator (out = front + (1 - front.a) * back) in the kd
// visibility order, the segments give the single-pass result up to float
// rounding: over is associative in exact arithmetic, and the per-block
// sums are exactly the single-pass sums split at block boundaries.
// Tolerance: a few float ulps per segment, < 2e-6 per channel in the tests
// (values are in [0, 1]; measured max ~3e-7).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "radixk/models/camera.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/volume.hpp"
#include "radixk/pixel.hpp"
#include "radixk/raster.hpp"
#include "radixk/rle.hpp"

namespace radixk {
namespace models {

/// Piecewise-linear transfer function over the normalised value
/// t = (v - lo) / (hi - lo) clamped to [0, 1]: straight colour (r, g, b in
/// [0, 1]) and extinction sigma (>= 0, per normalised unit length) at
/// control points ascending in t, linear in between; outside the first and
/// last points the end points' values hold.
struct TransferPoint {
  double t, r, g, b, sigma;
};
class TransferFunction {
 public:
  /// Throws Error unless there are >= 2 points, t ascending (strictly) in
  /// [0, 1], colours in [0, 1], sigma finite >= 0, and lo < hi, both finite.
  TransferFunction(std::vector<TransferPoint> points, double lo = 0.0, double hi = 1.0);

  const std::vector<TransferPoint>& points() const { return points_; }
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  /// The same points over a new value range [lo, hi].
  TransferFunction with_range(double lo, double hi) const;

  /// Colour and extinction at value v. Exactly sigma 0 where the
  /// surrounding points both have sigma 0 (empty space stays empty).
  void lookup(double v, double& r, double& g, double& b, double& sigma) const;
  /// Conservative: false only if lookup gives sigma exactly 0 for every
  /// value in [vmin, vmax] (so a sample whose value lies there adds
  /// nothing). The interval is widened by a small relative margin against
  /// the rounding of trilinear interpolation and of t; NaN gives true.
  bool may_be_opaque(double vmin, double vmax) const;

 private:
  std::vector<TransferPoint> points_;
  double lo_ = 0.0, hi_ = 1.0, inv_ = 1.0;
};

/// The transfer function for the supernova field (value in [0, 1]):
///   t < 0.14: transparent (upstream infall, empty space);
///   0.14 .. 0.45: post-shock turbulence, faint deep blue to teal;
///   0.45 .. 0.70: the shock shell, orange to yellow, denser;
///   0.70 .. 1.00: the core, yellow-white, nearly opaque.
/// So the core and the lobed shell show and most of the screen stays empty.
TransferFunction supernova_transfer_function();
/// A grey ramp for user data: transparent below t = 0.1, then white with
/// extinction rising linearly to `max_sigma` at t = 1.
TransferFunction ramp_transfer_function(double lo, double hi, double max_sigma = 8.0);

class RayCaster {
 public:
  /// step: distance between samples along a ray, in voxels (> 0, finite;
  /// 0.5 by default in the command). Throws Error naming the bad value.
  RayCaster(const Camera& camera, const TransferFunction& tf, double step);

  const Camera& camera() const { return camera_; }
  double step() const { return step_; }

  /// Pixels [x0, x1) of row y: the samples of those rays inside `block`,
  /// read from `data` (which must store with_ghost(block, dims, 1)).
  /// Pixels whose rays miss the block are empty (0, 0, 0, 0).
  void render_span(const VolumeGrid& data, const VoxelBox& block, std::int64_t y, std::int64_t x0,
                   std::int64_t x1, PixelRGBA32F* out) const;

  /// The block's encoded image over the full image, rendered only inside
  /// camera.screen_box(block) (encode_spans: memory ~ the box, no raster).
  /// Returns the box (empty if the block is off screen).
  Box render_block(const VolumeGrid& data, const VoxelBox& block, EncodedImage<RGBA32F>& out) const;
  /// The same over given boxes (e.g. the whole image, to test screen_box).
  void render_block(const VolumeGrid& data, const VoxelBox& block, const std::vector<Box>& boxes,
                    EncodedImage<RGBA32F>& out) const;
  /// The block rendered into a full raster over the whole image (tests, small images).
  Raster<RGBA32F> render_raster(const VolumeGrid& data, const VoxelBox& block) const;
  /// The serial reference: one pass over the whole volume (data must hold it).
  Raster<RGBA32F> render_serial(const VolumeGrid& whole) const;

 private:
  void check_data(const VolumeGrid& data, const VoxelBox& block) const;
  Camera camera_;
  TransferFunction tf_;
  double step_ = 0.5;
  double optical_step_ = 0.0;
};

}  // namespace models
}  // namespace radixk
