// Camera and projection for the volume renderer; screen-space bounding
// boxes of voxel blocks computed without rendering. Target radixk::models.
//
// World space is voxel space (volume.hpp): the volume is [0, nx) x [0, ny)
// x [0, nz), its centre c = dims / 2 the point the camera looks at.
//
// Screen: pixel (px, py) covers [px, px + 1) x [py, py + 1) of the screen
// plane, its ray goes through its centre (px + 0.5, py + 0.5); row 0 is the
// top. The camera's basis: forward f = normalised view direction (from the
// camera into the scene), right = normalise(f x up), true up u = right x f.
// A point at screen offset (a, b) world units from the centre along (right,
// u) is at pixel coordinates (W / 2 + a * s, H / 2 - b * s).
//
// Zoom: s = zoom * min(W, H) / D pixels per world unit, D = the length of
// the volume's diagonal. At zoom 1 the volume's bounding sphere just fits the
// shorter side of the image from any direction; zoom z scales the projected
// volume on the screen by z (zoom 2: twice as wide, 4x the area; parts may
// leave the image). The paper renders three zoom levels, the middle one 1.5;
// we use kZoomLevels = {1.0, 1.5, 2.0} (the outer two are our choice).
//
// Orthographic: every ray has direction f and starts at c + a right + b u
// - (D / 2 + 1) f, outside the volume. Perspective: every ray starts at the
// eye e = c - distance * (D / 2) * f (distance > 1: outside the bounding
// sphere) and goes through the point at offset (a, b) on the plane through c
// facing f, so on that plane the scale is the orthographic one.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "radixk/models/volume.hpp"
#include "radixk/types.hpp"

namespace radixk {
namespace models {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  double operator[](int a) const { return a == 0 ? x : a == 1 ? y : z; }
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
std::string to_string(const Vec3& v);
/// Parses "x,y,z"; throws Error naming the text.
Vec3 parse_vec3(const std::string& text);

/// The paper's three zoom levels (the middle one, 1.5, is the paper's).
inline constexpr double kZoomLevels[3] = {1.0, 1.5, 2.0};

enum class Projection { orthographic, perspective };

struct CameraParams {
  ImageSize image{1024, 1024};
  Vec3 view{-0.55, -0.35, -0.76};  ///< direction the camera looks (any length > 0)
  Vec3 up{0, 1, 0};                ///< must not be parallel to view
  double zoom = 1.0;               ///< > 0, see above
  Projection projection = Projection::orthographic;
  double distance = 3.0;           ///< perspective only: eye distance in bounding-sphere radii, > 1
};

/// A ray: origin + t * dir, dir of unit length.
struct Ray {
  Vec3 origin, dir;
};

class Camera {
 public:
  /// Throws Error naming the bad parameter (zero or non-finite view, up
  /// parallel to view, zoom <= 0, distance <= 1, invalid image size, ...).
  Camera(const CameraParams& params, const Dims3& dims);

  const CameraParams& params() const { return params_; }
  const Dims3& dims() const { return dims_; }
  const ImageSize& image() const { return params_.image; }
  Vec3 forward() const { return f_; }
  Vec3 right() const { return r_; }
  Vec3 up() const { return u_; }
  Vec3 center() const { return c_; }
  /// Perspective: the eye; orthographic: the centre moved back by D / 2 + 1.
  Vec3 eye() const { return e_; }
  bool perspective() const { return params_.projection == Projection::perspective; }
  /// Pixels per world unit on the plane through the centre.
  double scale() const { return s_; }

  /// The ray through the centre of pixel (px, py). A pure function of the
  /// camera and the pixel: every rank computes the same bits.
  Ray ray(std::int64_t px, std::int64_t py) const;
  /// Continuous screen position (pixel units, (0, 0) the top-left corner) of
  /// world point q; false if q is not in front of a perspective eye.
  bool project(const Vec3& q, double& sx, double& sy) const;

  /// Screen-space bounding box of the block: the projection of its 8
  /// corners, rounded outwards to whole pixels so that every pixel whose
  /// ray meets the block is inside (conservative by at most one pixel per
  /// side), clipped to the image; half-open, may be empty. A perspective
  /// block reaching behind the eye gets the whole image. O(1), renders
  /// nothing: what the simulator uses at large p.
  Box screen_box(const VoxelBox& block) const;

  /// The block's screen footprint row by row, without rendering: `box` is
  /// screen_box(block); rows[y - box.y0] is the half-open pixel span
  /// [x0, x1) of row y (inside the box, possibly empty) whose rays may meet
  /// the block: the convex hull of the 8 projected corners intersected with
  /// the strip [y, y + 1] (half a pixel either side of the row's ray
  /// centres), rounded outwards as in screen_box. So every pixel a render of
  /// the block can make nonempty is inside its row's span (tested against
  /// RayCaster). A perspective block reaching behind the eye gets full rows.
  /// O(rows). The modeled payload's coverage is the union of these over the
  /// block's visible sub-bricks (footprint.hpp; this alone with
  /// radixk-run --footprint-brick 0).
  struct Footprint {
    Box box;
    std::vector<std::pair<std::int64_t, std::int64_t>> rows;
  };
  Footprint screen_footprint(const VoxelBox& block) const;

 private:
  CameraParams params_;
  Dims3 dims_;
  Vec3 f_, r_, u_, c_, e_;
  double s_ = 1.0, half_diag_ = 1.0, eye_dist_ = 0.0;
};

/// The camera-side test at a kd split on `axis` at plane `plane`: true if
/// the low side [.., plane) is seen before the high side [plane, ..) along
/// every ray (orthographic: the view direction's component is >= 0;
/// perspective: the eye is below the plane). When rays cannot cross the
/// plane (parallel to it, or eye on it) either answer is correct; this
/// returns true then for orthographic and false for perspective.
bool low_side_first(const Camera& camera, int axis, double plane);

}  // namespace models
}  // namespace radixk
