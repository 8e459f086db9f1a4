#include "radixk/models/raycast.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace radixk {
namespace models {

// ---------------------------------------------------------------------------
// Transfer functions

TransferFunction::TransferFunction(std::vector<TransferPoint> points, double lo, double hi)
    : points_(std::move(points)), lo_(lo), hi_(hi) {
  if (points_.size() < 2)
    throw Error("transfer function: " + std::to_string(points_.size()) + " control points; give at least 2");
  if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi))
    throw Error("transfer function: value range [" + std::to_string(lo) + ", " + std::to_string(hi) +
                "] must be finite with lo < hi");
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const TransferPoint& p = points_[i];
    const std::string at = "transfer function point " + std::to_string(i) + " (t = " + std::to_string(p.t) + ")";
    if (!(p.t >= 0.0 && p.t <= 1.0)) throw Error(at + ": t must be in [0, 1]");
    if (i > 0 && !(p.t > points_[i - 1].t)) throw Error(at + ": t must be strictly ascending");
    for (double c : {p.r, p.g, p.b})
      if (!(c >= 0.0 && c <= 1.0)) throw Error(at + ": colour " + std::to_string(c) + " must be in [0, 1]");
    if (!(std::isfinite(p.sigma) && p.sigma >= 0.0))
      throw Error(at + ": extinction sigma " + std::to_string(p.sigma) + " must be finite and >= 0");
  }
  inv_ = 1.0 / (hi_ - lo_);
}

TransferFunction TransferFunction::with_range(double lo, double hi) const { return TransferFunction(points_, lo, hi); }

void TransferFunction::lookup(double v, double& r, double& g, double& b, double& sigma) const {
  const double t = (v - lo_) * inv_;
  const TransferPoint* P = points_.data();
  const std::size_t n = points_.size();
  if (!(t > P[0].t)) {
    r = P[0].r, g = P[0].g, b = P[0].b, sigma = P[0].sigma;
    return;
  }
  if (!(t < P[n - 1].t)) {
    r = P[n - 1].r, g = P[n - 1].g, b = P[n - 1].b, sigma = P[n - 1].sigma;
    return;
  }
  std::size_t i = 1;
  while (P[i].t < t) ++i;
  const TransferPoint& a = P[i - 1];
  const TransferPoint& c = P[i];
  const double w = (t - a.t) / (c.t - a.t);
  r = a.r + w * (c.r - a.r);
  g = a.g + w * (c.g - a.g);
  b = a.b + w * (c.b - a.b);
  sigma = (a.sigma == 0.0 && c.sigma == 0.0) ? 0.0 : a.sigma + w * (c.sigma - a.sigma);
}

bool TransferFunction::may_be_opaque(double vmin, double vmax) const {
  if (!(vmin <= vmax)) return true;  // NaN (or a reversed range): assume the worst
  // Interpolated values may leave [vmin, vmax] by a few ulps of the largest
  // magnitude involved; t = (v - lo) * inv_ rounds too.
  const double margin = 1e-12 * std::max({std::fabs(vmin), std::fabs(vmax), std::fabs(lo_), std::fabs(hi_)}) +
                        1e-300;
  const double t0 = (vmin - margin - lo_) * inv_ - 1e-9, t1 = (vmax + margin - lo_) * inv_ + 1e-9;
  const TransferPoint* P = points_.data();
  const std::size_t n = points_.size();
  if (t0 <= P[0].t && P[0].sigma > 0.0) return true;          // the held first value
  if (t1 >= P[n - 1].t && P[n - 1].sigma > 0.0) return true;  // the held last value
  for (std::size_t i = 1; i < n; ++i)  // segment [P[i-1].t, P[i].t]: zero only if both ends are
    if ((P[i - 1].sigma > 0.0 || P[i].sigma > 0.0) && t0 <= P[i].t && t1 >= P[i - 1].t) return true;
  return false;
}

TransferFunction supernova_transfer_function() {
  return TransferFunction({
      {0.00, 0.00, 0.00, 0.00, 0.0},
      {0.14, 0.05, 0.10, 0.40, 0.0},
      {0.20, 0.08, 0.25, 0.90, 0.8},
      {0.32, 0.05, 0.60, 0.95, 2.2},
      {0.44, 0.30, 0.90, 0.80, 2.8},
      {0.52, 0.95, 0.45, 0.12, 3.0},
      {0.62, 1.00, 0.70, 0.22, 7.0},
      {0.72, 1.00, 0.86, 0.45, 10.0},
      {0.86, 1.00, 0.95, 0.78, 40.0},
      {1.00, 1.00, 1.00, 1.00, 120.0},
  });
}

TransferFunction ramp_transfer_function(double lo, double hi, double max_sigma) {
  if (!(std::isfinite(max_sigma) && max_sigma > 0))
    throw Error("ramp transfer function: max_sigma " + std::to_string(max_sigma) + " must be finite and > 0");
  return TransferFunction({{0.0, 1, 1, 1, 0.0}, {0.1, 1, 1, 1, 0.0}, {1.0, 1, 1, 1, max_sigma}}, lo, hi);
}

// ---------------------------------------------------------------------------
// Ray caster

RayCaster::RayCaster(const Camera& camera, const TransferFunction& tf, double step)
    : camera_(camera), tf_(tf), step_(step) {
  if (!(std::isfinite(step) && step > 0.0))
    throw Error("ray caster: step " + std::to_string(step) + " voxels must be finite and > 0 (0.5 is a good default)");
  const Dims3& d = camera.dims();
  const double longest = static_cast<double>(std::max(d.nx, std::max(d.ny, d.nz)));
  if (step > longest)
    throw Error("ray caster: step " + std::to_string(step) + " voxels is longer than the volume (" +
                std::to_string(longest) + " voxels); use a step of about 0.5");
  optical_step_ = step * 2.0 / longest;
}

void RayCaster::check_data(const VolumeGrid& data, const VoxelBox& block) const {
  if (data.dims() != camera_.dims())
    throw Error("ray caster: data of a " + to_string(data.dims()) + " volume, camera made for " +
                to_string(camera_.dims()));
  const VoxelBox need = with_ghost(block, data.dims(), 1);
  for (int a = 0; a < 3; ++a) {
    const auto i = static_cast<std::size_t>(a);
    if (block.lo[i] < 0 || block.hi[i] > data.dims()[a] || block.lo[i] >= block.hi[i])
      throw Error("ray caster: block " + to_string(block) + " is empty or not inside the " + to_string(data.dims()) +
                  " volume");
    if (data.stored().lo[i] > need.lo[i] || data.stored().hi[i] < need.hi[i])
      throw Error("ray caster: data stores " + to_string(data.stored()) + " but block " + to_string(block) +
                  " needs " + to_string(need) + " (the block with one ghost voxel per side)");
  }
}

void RayCaster::render_span(const VolumeGrid& data, const VoxelBox& block, std::int64_t y, std::int64_t x0,
                            std::int64_t x1, PixelRGBA32F* out) const {
  const double lo[3] = {static_cast<double>(block.lo[0]), static_cast<double>(block.lo[1]),
                        static_cast<double>(block.lo[2])};
  const double hi[3] = {static_cast<double>(block.hi[0]), static_cast<double>(block.hi[1]),
                        static_cast<double>(block.hi[2])};
  for (std::int64_t x = x0; x < x1; ++x) {
    PixelRGBA32F& px = out[x - x0];
    px = {0.0f, 0.0f, 0.0f, 0.0f};
    const Ray ray = camera_.ray(x, y);
    const double o[3] = {ray.origin.x, ray.origin.y, ray.origin.z};
    const double d[3] = {ray.dir.x, ray.dir.y, ray.dir.z};
    // Slab test, only to bound the candidate samples; which samples are
    // taken is decided below, exactly, by each sample's position.
    double tmin = 0.0, tmax = std::numeric_limits<double>::infinity();
    bool miss = false;
    for (int a = 0; a < 3 && !miss; ++a) {
      if (d[a] == 0.0) {
        miss = !(o[a] >= lo[a] && o[a] < hi[a]);
      } else {
        double t0 = (lo[a] - o[a]) / d[a], t1 = (hi[a] - o[a]) / d[a];
        if (t0 > t1) std::swap(t0, t1);
        tmin = std::max(tmin, t0);
        tmax = std::min(tmax, t1);
      }
    }
    if (miss || tmax < tmin - step_) continue;
    const std::int64_t kmin = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor(tmin / step_)) - 1);
    const std::int64_t kmax = static_cast<std::int64_t>(std::ceil(tmax / step_)) + 1;
    double C[3] = {0.0, 0.0, 0.0}, A = 0.0;
    for (std::int64_t k = kmin; k <= kmax; ++k) {
      const double t = static_cast<double>(k) * step_;
      const double q[3] = {o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]};
      if (!(q[0] >= lo[0] && q[0] < hi[0] && q[1] >= lo[1] && q[1] < hi[1] && q[2] >= lo[2] && q[2] < hi[2]))
        continue;
      const double v = data.sample(q[0], q[1], q[2]);
      double r, g, b, sigma;
      tf_.lookup(v, r, g, b, sigma);
      if (sigma == 0.0) continue;
      const double alpha = -std::expm1(-sigma * optical_step_);
      const double w = (1.0 - A) * alpha;  // no early termination
      C[0] += w * r;
      C[1] += w * g;
      C[2] += w * b;
      A += w;
    }
    px = {static_cast<float>(C[0]), static_cast<float>(C[1]), static_cast<float>(C[2]),
          static_cast<float>(std::min(1.0, A))};
  }
}

void RayCaster::render_block(const VolumeGrid& data, const VoxelBox& block, const std::vector<Box>& boxes,
                             EncodedImage<RGBA32F>& out) const {
  check_data(data, block);
  encode_spans<RGBA32F>(
      camera_.image(), boxes,
      [&](std::int64_t y, std::int64_t x0, std::int64_t x1, PixelRGBA32F* dst) {
        render_span(data, block, y, x0, x1, dst);
      },
      out);
}

Box RayCaster::render_block(const VolumeGrid& data, const VoxelBox& block, EncodedImage<RGBA32F>& out) const {
  const Box box = camera_.screen_box(block);
  std::vector<Box> boxes;
  if (!box.empty()) boxes.push_back(box);
  render_block(data, block, boxes, out);
  return box;
}

Raster<RGBA32F> RayCaster::render_raster(const VolumeGrid& data, const VoxelBox& block) const {
  check_data(data, block);
  Raster<RGBA32F> img(camera_.image());
  for (std::int64_t y = 0; y < img.size().height; ++y) render_span(data, block, y, 0, img.size().width, img.row(y));
  return img;
}

Raster<RGBA32F> RayCaster::render_serial(const VolumeGrid& whole) const {
  const VoxelBox all = whole_box(whole.dims());
  check_data(whole, all);
  Raster<RGBA32F> img(camera_.image());
  const Box box = camera_.screen_box(all);
  for (std::int64_t y = box.y0; y < box.y1; ++y)
    render_span(whole, all, y, box.x0, box.x1, img.row(y) + box.x0);
  return img;
}

}  // namespace models
}  // namespace radixk
