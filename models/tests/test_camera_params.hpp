// Shared by the models tests that render or project a volume: camera
// parameters for a view direction and zoom at a small image size of the
// test's choice, with up = +y unless the view is (nearly) along y, then
// alt_up.
#pragma once

#include <cmath>

#include "radixk/models/camera.hpp"

namespace radixk::models::test_support {

inline CameraParams camera_params(ImageSize image, Vec3 view, double zoom, Projection proj, double distance = 2.5,
                                  Vec3 alt_up = {1, 0, 0}) {
  CameraParams cp;
  cp.image = image;
  cp.view = view;
  cp.up = std::fabs(view.y) > 0.9 * std::sqrt(dot(view, view)) ? alt_up : Vec3{0, 1, 0};
  cp.zoom = zoom;
  cp.projection = proj;
  cp.distance = distance;
  return cp;
}

}  // namespace radixk::models::test_support
