#include "radixk/models/camera.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

namespace radixk {
namespace models {
namespace {

bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
double norm(const Vec3& v) { return std::sqrt(dot(v, v)); }
Vec3 normalized(const Vec3& v) { return (1.0 / norm(v)) * v; }

}  // namespace

std::string to_string(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%g,%g,%g", v.x, v.y, v.z);
  return buf;
}

Vec3 parse_vec3(const std::string& text) {
  double v[3];
  std::size_t pos = 0;
  for (int a = 0; a < 3; ++a) {
    const std::size_t end = a < 2 ? text.find(',', pos) : text.size();
    if (end == std::string::npos) throw Error("vector '" + text + "': write three numbers x,y,z, e.g. -1,-0.5,-0.7");
    const std::string part = text.substr(pos, end - pos);
    char* stop = nullptr;
    v[a] = std::strtod(part.c_str(), &stop);
    if (part.empty() || stop != part.c_str() + part.size() || !std::isfinite(v[a]))
      throw Error("vector '" + text + "': '" + part + "' is not a finite number; write x,y,z, e.g. -1,-0.5,-0.7");
    pos = end + 1;
  }
  return {v[0], v[1], v[2]};
}

Camera::Camera(const CameraParams& params, const Dims3& dims) : params_(params), dims_(dims) {
  validate(params.image);
  validate(dims);
  if (!finite(params.view) || norm(params.view) < 1e-12)
    throw Error("camera: view direction " + to_string(params.view) + " must be finite and nonzero");
  if (!finite(params.up) || norm(params.up) < 1e-12)
    throw Error("camera: up vector " + to_string(params.up) + " must be finite and nonzero");
  if (!(std::isfinite(params.zoom) && params.zoom > 0))
    throw Error("camera: zoom " + std::to_string(params.zoom) +
                " must be finite and > 0 (1 fits the volume's bounding sphere to the image)");
  if (params.projection == Projection::perspective && !(std::isfinite(params.distance) && params.distance > 1.0))
    throw Error("camera: perspective distance " + std::to_string(params.distance) +
                " must be > 1 bounding-sphere radius (the eye must be outside the volume)");
  f_ = normalized(params.view);
  const Vec3 r = cross(f_, normalized(params.up));
  if (norm(r) < 1e-6)
    throw Error("camera: up vector " + to_string(params.up) + " is parallel to the view direction " +
                to_string(params.view) + "; choose another up vector");
  r_ = normalized(r);
  u_ = cross(r_, f_);
  c_ = {dims.nx / 2.0, dims.ny / 2.0, dims.nz / 2.0};
  const double diag = std::sqrt(static_cast<double>(dims.nx) * dims.nx + static_cast<double>(dims.ny) * dims.ny +
                                static_cast<double>(dims.nz) * dims.nz);
  half_diag_ = diag / 2.0;
  s_ = params.zoom * static_cast<double>(std::min(params.image.width, params.image.height)) / diag;
  if (perspective()) {
    eye_dist_ = params.distance * half_diag_;
    e_ = c_ - eye_dist_ * f_;
  } else {
    e_ = c_ - (half_diag_ + 1.0) * f_;
  }
}

Ray Camera::ray(std::int64_t px, std::int64_t py) const {
  const double a = (static_cast<double>(px) + 0.5 - 0.5 * static_cast<double>(params_.image.width)) / s_;
  const double b = (0.5 * static_cast<double>(params_.image.height) - (static_cast<double>(py) + 0.5)) / s_;
  if (!perspective()) return {e_ + a * r_ + b * u_, f_};
  return {e_, normalized(a * r_ + b * u_ + eye_dist_ * f_)};
}

bool Camera::project(const Vec3& q, double& sx, double& sy) const {
  const Vec3 d = q - (perspective() ? e_ : c_);
  double a = dot(d, r_), b = dot(d, u_);
  if (perspective()) {
    const double depth = dot(d, f_);
    if (!(depth > 1e-9 * half_diag_)) return false;
    a *= eye_dist_ / depth;
    b *= eye_dist_ / depth;
  }
  sx = 0.5 * static_cast<double>(params_.image.width) + a * s_;
  sy = 0.5 * static_cast<double>(params_.image.height) - b * s_;
  return true;
}

Box Camera::screen_box(const VoxelBox& block) const {
  const std::int64_t W = params_.image.width, H = params_.image.height;
  if (block.empty()) return {0, 0, 0, 0};
  double xmin = std::numeric_limits<double>::infinity(), ymin = xmin, xmax = -xmin, ymax = -xmin;
  for (int c = 0; c < 8; ++c) {
    const Vec3 q{static_cast<double>((c & 1) ? block.hi[0] : block.lo[0]),
                 static_cast<double>((c & 2) ? block.hi[1] : block.lo[1]),
                 static_cast<double>((c & 4) ? block.hi[2] : block.lo[2])};
    double sx, sy;
    if (!project(q, sx, sy)) return {0, 0, W, H};  // reaches behind the eye: be conservative
    xmin = std::min(xmin, sx);
    xmax = std::max(xmax, sx);
    ymin = std::min(ymin, sy);
    ymax = std::max(ymax, sy);
  }
  // Pixel px's ray goes through px + 0.5: px in [xmin - 0.5, xmax - 0.5],
  // widened by up to one pixel on each side against rounding.
  auto clampd = [](double v, std::int64_t lo, std::int64_t hi) {
    if (!(v > static_cast<double>(lo))) return lo;
    if (!(v < static_cast<double>(hi))) return hi;
    return static_cast<std::int64_t>(v);
  };
  const std::int64_t x0 = clampd(std::floor(xmin - 0.5), 0, W);
  const std::int64_t x1 = clampd(std::ceil(xmax - 0.5) + 1.0, 0, W);
  const std::int64_t y0 = clampd(std::floor(ymin - 0.5), 0, H);
  const std::int64_t y1 = clampd(std::ceil(ymax - 0.5) + 1.0, 0, H);
  if (x1 <= x0 || y1 <= y0) return {0, 0, 0, 0};
  return {x0, y0, x1, y1};
}

Camera::Footprint Camera::screen_footprint(const VoxelBox& block) const {
  Footprint fp;
  fp.box = screen_box(block);
  const Box& b = fp.box;
  if (b.empty()) return fp;
  fp.rows.assign(static_cast<std::size_t>(b.y1 - b.y0), {b.x0, b.x1});
  double sx[8], sy[8];
  for (int c = 0; c < 8; ++c) {
    const Vec3 q{static_cast<double>((c & 1) ? block.hi[0] : block.lo[0]),
                 static_cast<double>((c & 2) ? block.hi[1] : block.lo[1]),
                 static_cast<double>((c & 4) ? block.hi[2] : block.lo[2])};
    if (!project(q, sx[c], sy[c])) return fp;  // behind the eye: full rows, as screen_box
  }
  for (std::int64_t y = b.y0; y < b.y1; ++y) {
    // x-range of hull(corners) within the strip [ya, yb]: the hull's
    // intersection with the strip is a convex polygon whose vertices are
    // corners inside the strip or crossings of hull edges with its
    // boundaries; clipping all 28 corner-to-corner segments to the strip
    // visits all of those and nothing outside the hull.
    const double ya = static_cast<double>(y), yb = static_cast<double>(y + 1);
    double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
    for (int i = 0; i < 8; ++i)
      for (int j = i; j < 8; ++j) {
        const double x0 = sx[i], y0 = sy[i], dx = sx[j] - sx[i], dy = sy[j] - sy[i];
        double t0 = 0.0, t1 = 1.0;
        if (dy == 0.0) {
          if (y0 < ya || y0 > yb) continue;
        } else {
          double ta = (ya - y0) / dy, tb = (yb - y0) / dy;
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
          if (t0 > t1) continue;
        }
        const double xa = x0 + t0 * dx, xb = x0 + t1 * dx;
        xmin = std::min({xmin, xa, xb});
        xmax = std::max({xmax, xa, xb});
      }
    auto& row = fp.rows[static_cast<std::size_t>(y - b.y0)];
    if (!(xmin <= xmax)) {
      row = {b.x0, b.x0};
      continue;
    }
    const double lo = std::floor(xmin - 0.5), hi = std::ceil(xmax - 0.5) + 1.0;
    const std::int64_t x0 = lo <= static_cast<double>(b.x0) ? b.x0 : lo >= static_cast<double>(b.x1) ? b.x1 : static_cast<std::int64_t>(lo);
    const std::int64_t x1 = hi <= static_cast<double>(b.x0) ? b.x0 : hi >= static_cast<double>(b.x1) ? b.x1 : static_cast<std::int64_t>(hi);
    row = x1 > x0 ? std::make_pair(x0, x1) : std::make_pair(b.x0, b.x0);
  }
  return fp;
}

bool low_side_first(const Camera& camera, int axis, double plane) {
  if (camera.perspective()) return camera.eye()[axis] < plane;
  return camera.forward()[axis] >= 0.0;
}

}  // namespace models
}  // namespace radixk
