// Command-line set-up of the volume-rendering workload, shared by
// radixk-volume (one process) and radixk-run --workload volume (MPI / SMPI):
// the options (data: procedural field or raw file, transfer function,
// camera), their parsing and validation, and the scene they describe.
// Header-only; needs CLI11 (only the programs include it). No global state:
// every rank builds its own VolumeScene from its own copy of the options.
#pragma once

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "radixk/models/camera.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/models/volume.hpp"
#include "radixk/types.hpp"

namespace radixk {
namespace models {

/// "WxH", e.g. 1024x768; throws Error naming the text.
inline ImageSize parse_image_size(const std::string& s) {
  const auto x = s.find_first_of("xX");
  auto bad = [&]() { return Error("image size '" + s + "': write WxH, e.g. 1024x768"); };
  if (x == std::string::npos) throw bad();
  try {
    std::size_t a = 0, b = 0;
    const long long w = std::stoll(s.substr(0, x), &a);
    const long long h = std::stoll(s.substr(x + 1), &b);
    if (a != x || b != s.size() - x - 1) throw bad();
    ImageSize size{w, h};
    validate(size);
    return size;
  } catch (const std::logic_error&) {
    throw bad();
  }
}

/// Exactly n comma-separated finite numbers; throws Error naming `what`.
inline std::vector<double> parse_number_list(const std::string& s, std::size_t n, const char* what) {
  std::vector<double> v;
  std::size_t pos = 0;
  while (pos <= s.size()) {
    const std::size_t e = std::min(s.find(',', pos), s.size());
    const std::string part = s.substr(pos, e - pos);
    char* stop = nullptr;
    const double d = std::strtod(part.c_str(), &stop);
    if (part.empty() || stop != part.c_str() + part.size() || !std::isfinite(d))
      throw Error(std::string(what) + " '" + s + "': '" + part + "' is not a finite number");
    v.push_back(d);
    pos = e + 1;
  }
  if (v.size() != n)
    throw Error(std::string(what) + " '" + s + "': expected " + std::to_string(n) + " comma-separated numbers");
  return v;
}

/// Tolerance of the distributed render + composite against the single-pass
/// serial render, per float channel (raycast.hpp: measured max ~3e-7).
inline constexpr double kVolumeCheckTolerance = 2e-6;

/// The volume workload's options as given on the command line.
struct VolumeOptions {
  std::string dims_text = "128";
  std::uint64_t seed = 7;
  std::string raw_path, raw_type = "float32", raw_dims, sidecar, range_text, tf_name;
  std::string view_text = "-0.55,-0.35,-0.76", up_text = "0,1,0";
  double zoom = 1.0, step = 0.5, distance = 3.0;
  bool perspective = false;
};

/// Registers the data, transfer-function and camera options. With
/// `own_zoom_seed` false the program registers --zoom and --seed itself
/// (radixk-run shares them with the synthetic workload) and copies them in.
/// `dims_flag` is the procedural-resolution option's name(s).
inline void add_volume_options(CLI::App& app, VolumeOptions& o, bool own_zoom_seed,
                               const std::string& dims_flag = "-n,--volume", const std::string& raw_dims_flag = "--dims",
                               const std::string& raw_type_flag = "--type") {
  app.add_option(dims_flag, o.dims_text, "procedural volume resolution: N or NXxNYxNZ")->capture_default_str();
  if (own_zoom_seed) app.add_option("--seed", o.seed, "procedural field seed")->capture_default_str();
  app.add_option("--raw", o.raw_path, "render this raw volume file instead (little-endian, x fastest)");
  app.add_option(raw_dims_flag, o.raw_dims, "raw file dims N or NXxNYxNZ (else read from the sidecar FILE.json)");
  app.add_option(raw_type_flag, o.raw_type, "raw voxel type: float32 or uint8")->capture_default_str();
  app.add_option("--sidecar", o.sidecar, "sidecar JSON (default FILE.json) with dims, type, range");
  app.add_option("--range", o.range_text,
                 "value range lo,hi the transfer function spans (default: sidecar, else min,max of the data)");
  app.add_option("--tf", o.tf_name, "transfer function: supernova (default for procedural) or ramp (default for raw)");
  app.add_option("--view", o.view_text, "view direction x,y,z (camera looks along it)")->capture_default_str();
  app.add_option("--up", o.up_text, "up vector x,y,z")->capture_default_str();
  if (own_zoom_seed)
    app.add_option("-z,--zoom", o.zoom,
                   "zoom: scales the projected volume on screen; 1 fits the bounding sphere to the shorter side "
                   "(our three levels: 1.0, 1.5 = the paper's middle one, 2.0)")
        ->capture_default_str();
  app.add_flag("--perspective", o.perspective, "perspective projection (default orthographic)");
  app.add_option("--distance", o.distance, "perspective eye distance in bounding-sphere radii (> 1)")
      ->capture_default_str();
  app.add_option("--step", o.step, "sample spacing along rays, voxels")->capture_default_str();
}

/// The scene the options describe: data source, dims, transfer function,
/// camera. Cheap to build (no voxels read or sampled) unless the value
/// range of a raw file must be measured (no --range, no sidecar range, and
/// need_range): then one pass over the file.
struct VolumeScene {
  bool use_raw = false;
  SupernovaParams field;
  RawVolumeInfo info;
  Dims3 dims;
  double lo = 0.0, hi = 1.0;
  bool range_measured = false;  ///< lo, hi come from a pass over the raw file
  /// lo, hi are the data's real range (procedural: [0, 1] or --range; raw:
  /// --range, the sidecar's, or measured); false only for a raw file whose
  /// range was not needed (then the transfer function's range is a guess).
  bool range_known = true;
  std::string tf_name;
  TransferFunction tf = supernova_transfer_function();
  CameraParams camera;

  /// The voxels of `stored` (a block with its ghost layer): sampled or read.
  VolumeGrid data(const VoxelBox& stored) const {
    return use_raw ? read_raw(info, stored) : sample_supernova(field, dims, stored);
  }
  /// The whole volume (the serial reference).
  VolumeGrid whole() const { return use_raw ? read_raw(info) : sample_supernova(field, dims); }
};

/// Validates the options and builds the scene for an image of `image`
/// pixels. Throws Error naming the bad option.
inline VolumeScene make_volume_scene(const VolumeOptions& o, const ImageSize& image, bool need_range = true) {
  VolumeScene s;
  s.use_raw = !o.raw_path.empty();
  s.field.seed = o.seed;
  if (s.use_raw) {
    if (!o.raw_dims.empty())
      s.info = open_raw(o.raw_path, parse_dims(o.raw_dims), parse_raw_type(o.raw_type));
    else
      s.info = open_raw_with_sidecar(o.raw_path, o.sidecar);
    s.dims = s.info.dims;
  } else {
    s.dims = parse_dims(o.dims_text);
    validate(s.field);
  }
  s.tf_name = o.tf_name.empty() ? (s.use_raw ? "ramp" : "supernova") : o.tf_name;
  if (!o.range_text.empty()) {
    const auto r = parse_number_list(o.range_text, 2, "--range");
    s.lo = r[0];
    s.hi = r[1];
  } else if (s.use_raw && s.info.has_range) {
    s.lo = s.info.range[0];
    s.hi = s.info.range[1];
  } else if (s.use_raw && need_range) {
    const auto r = raw_value_range(s.info);
    s.lo = r[0];
    s.hi = r[1] > r[0] ? r[1] : r[0] + 1.0;
    s.range_measured = true;
  } else if (s.use_raw) {
    s.range_known = false;
  }
  if (s.tf_name == "supernova") s.tf = supernova_transfer_function().with_range(s.lo, s.hi);
  else if (s.tf_name == "ramp") s.tf = ramp_transfer_function(s.lo, s.hi);
  else throw Error("--tf '" + s.tf_name + "': use supernova or ramp");
  s.camera.image = image;
  s.camera.view = parse_vec3(o.view_text);
  s.camera.up = parse_vec3(o.up_text);
  s.camera.zoom = o.zoom;
  s.camera.projection = o.perspective ? Projection::perspective : Projection::orthographic;
  s.camera.distance = o.distance;
  (void)Camera(s.camera, s.dims);  // validates the camera now, naming the bad parameter
  if (!(std::isfinite(o.step) && o.step > 0))
    throw Error("--step " + std::to_string(o.step) + ": the sample spacing must be finite and > 0");
  return s;
}

}  // namespace models
}  // namespace radixk
