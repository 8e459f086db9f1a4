// Shared by the models tests that render or project a volume: camera
// parameters for a view direction and zoom, with an up vector that is never
// (nearly) parallel to the view, at a small image size of the test's choice.
#pragma once

#include <cmath>

#include "radixk/models/camera.hpp"

namespace radixk::models::test_support {

inline CameraParams camera_params(ImageSize image, Vec3 view, double zoom, Projection proj) {
  CameraParams cp;
  cp.image = image;
  cp.view = view;
  cp.up = std::fabs(view.y) > 0.9 * std::sqrt(dot(view, view)) ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  cp.zoom = zoom;
  cp.projection = proj;
  cp.distance = 2.5;
  return cp;
}

}  // namespace radixk::models::test_support
