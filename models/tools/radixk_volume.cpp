// radixk-volume: the volume-rendering workload in one process. Partitions
// the procedural supernova field (or a raw volume file) into p kd blocks,
// renders each block separately as its rank would (only its own voxels and
// ghost layer, only inside its screen box, straight into an encoded image),
// composites the p images in the kd visibility order (composite_in_order)
// and writes a PNG (and optionally OpenEXR). Prints timings and a summary
// of the screen boxes; --check compares with the single-pass serial render.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "radixk/composite.hpp"
#include "radixk/imageio.hpp"
#include "radixk/models/camera.hpp"
#include "radixk/models/kd_partition.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/models/volume.hpp"
#include "radixk/models/volume_cli.hpp"
#include "radixk/rle.hpp"

namespace {

using namespace radixk;
using namespace radixk::models;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

int run(int argc, char** argv) {
  CLI::App app{
      "radixk-volume: render the volume workload with P ranks in one process (each rank's kd block\n"
      "separately, encoded over its screen box), composite in the kd visibility order, write a PNG.\n"
      "Data: the procedural supernova (SASI-like lobed shock around a dense core) or a raw file."};
  int procs = 8;
  VolumeOptions vo;
  std::string image_text = "1024x1024";
  bool check = false, transparent = false, list_boxes = false;
  std::string out_png = "volume.png", out_exr, background_text = "0,0,0", write_raw_path;

  app.add_option("-p,--procs", procs, "number of ranks (kd blocks), any p >= 1")->capture_default_str();
  add_volume_options(app, vo, true);
  app.add_option("-s,--image", image_text, "image size WxH")->capture_default_str();
  app.add_option("-o,--out", out_png, "PNG output (empty: none)")->capture_default_str();
  app.add_option("--exr", out_exr, "OpenEXR output (float RGBA, premultiplied)");
  app.add_option("--background", background_text, "PNG background r,g,b in [0,1] (the image is flattened onto it)")
      ->capture_default_str();
  app.add_flag("--transparent", transparent, "write the PNG with alpha instead of flattening");
  app.add_option("--write-raw", write_raw_path, "also write the procedural volume as a float32 raw file (+ .json sidecar)");
  app.add_flag("--boxes", list_boxes, "print every rank's block and screen box");
  app.add_flag("--check", check, "also render the whole volume in one pass and compare");
  CLI11_PARSE(app, argc, argv);

  // ---- set-up ----
  const VolumeScene scene = make_volume_scene(vo, parse_image_size(image_text));
  const bool use_raw = scene.use_raw;
  const Dims3 dims = scene.dims;
  const CameraParams& cp = scene.camera;
  const std::string& raw_path = vo.raw_path;
  const bool perspective = vo.perspective;
  const double zoom = vo.zoom, step = vo.step;
  if (scene.range_measured)
    std::printf("value range of %s: [%g, %g]\n", raw_path.c_str(), scene.lo,
                scene.hi);
  const Camera camera(cp, dims);
  const RayCaster caster(camera, scene.tf, step);
  const KdPartition kd(dims, procs);
  PngOptions png;
  if (!transparent) {
    const auto bg = parse_number_list(background_text, 3, "--background");
    png.flatten = true;
    for (int i = 0; i < 3; ++i) png.background[i] = static_cast<float>(bg[static_cast<std::size_t>(i)]);
  }
  if (!out_png.empty()) check_writable(out_png);
  if (!out_exr.empty()) check_writable(out_exr);

  std::printf("volume %s (%s), p = %d, image %s, %s, zoom %g, view %s, step %g voxels\n", to_string(dims).c_str(),
              use_raw ? raw_path.c_str() : "procedural supernova", procs, to_string(cp.image).c_str(),
              perspective ? "perspective" : "orthographic", zoom, to_string(cp.view).c_str(), step);

  if (!write_raw_path.empty()) {
    if (use_raw) throw Error("--write-raw writes the procedural volume; drop --raw");
    const auto t0 = Clock::now();
    write_raw(write_raw_path, scene.whole(), RawType::float32, true);
    std::printf("wrote %s (+ .json) in %.3f s\n", write_raw_path.c_str(), seconds_since(t0));
  }

  // ---- each rank: its block, its data, its encoded image ----
  std::vector<EncodedImage<RGBA32F>> images(static_cast<std::size_t>(procs));
  std::vector<Box> boxes(static_cast<std::size_t>(procs));
  double t_data = 0, t_render = 0, t_max_rank = 0;
  std::uint64_t voxels = 0, nonempty = 0;
  for (int r = 0; r < procs; ++r) {
    const VoxelBox block = kd.block(r);
    const auto t0 = Clock::now();
    const VoxelBox stored = with_ghost(block, dims, 1);
    const VolumeGrid data = scene.data(stored);
    const double td = seconds_since(t0);
    const auto t1 = Clock::now();
    boxes[static_cast<std::size_t>(r)] = caster.render_block(data, block, images[static_cast<std::size_t>(r)]);
    const double tr = seconds_since(t1);
    t_data += td;
    t_render += tr;
    t_max_rank = std::max(t_max_rank, td + tr);
    voxels += block.voxels();
    nonempty += images[static_cast<std::size_t>(r)].npixels();
    if (list_boxes)
      std::printf("  rank %4d  block %-32s  box %-28s  %llu nonempty pixels\n", r, to_string(block).c_str(),
                  to_string(boxes[static_cast<std::size_t>(r)]).c_str(),
                  static_cast<unsigned long long>(images[static_cast<std::size_t>(r)].npixels()));
  }

  // ---- composite in the kd visibility order ----
  const auto t2 = Clock::now();
  const std::vector<int> order = kd.visibility_order(camera);
  std::vector<EncodedView<RGBA32F>> views;
  for (const auto& im : images) views.push_back(im.view());
  EncodedImage<RGBA32F> result;
  CompositeScratch<RGBA32F> scratch;
  const CompositeStats st = composite_in_order(views, order, result, scratch);
  const double t_comp = seconds_since(t2);

  // ---- screen boxes summary ----
  const double img_px = static_cast<double>(cp.image.pixels());
  std::uint64_t amin = UINT64_MAX, amax = 0, asum = 0;
  int nempty = 0;
  for (const Box& b : boxes) {
    if (b.empty()) ++nempty;
    amin = std::min(amin, b.area());
    amax = std::max(amax, b.area());
    asum += b.area();
  }
  std::vector<Box> nonempty_boxes;
  for (const Box& b : boxes)
    if (!b.empty()) nonempty_boxes.push_back(b);
  const double amean = static_cast<double>(asum) / procs;
  double var = 0;
  for (const Box& b : boxes) var += (static_cast<double>(b.area()) - amean) * (static_cast<double>(b.area()) - amean);
  const double cv = amean > 0 ? std::sqrt(var / procs) / amean : 0.0;
  std::printf("screen boxes: %d ranks, %d off screen; area per rank min %.4f, mean %.4f, max %.4f of the image "
              "(cv %.3f); sum %.3f images, union %.3f of the image\n",
              procs, nempty, amin / img_px, amean / img_px, amax / img_px, cv, asum / img_px,
              union_area(nonempty_boxes) / img_px);
  std::printf("pixels: %llu nonempty rendered over all ranks (%.1f%% of box area), final image %llu nonempty "
              "(%.1f%% of the image); composite blended %llu, copied %llu\n",
              static_cast<unsigned long long>(nonempty), asum ? 100.0 * nonempty / asum : 0.0,
              static_cast<unsigned long long>(result.npixels()), 100.0 * result.npixels() / img_px,
              static_cast<unsigned long long>(st.blended), static_cast<unsigned long long>(st.copied));
  std::printf("time: data %.3f s, render %.3f s (all ranks, one after another; slowest rank %.3f s), "
              "composite %.3f s\n",
              t_data, t_render, t_max_rank, t_comp);

  if (!out_png.empty()) {
    const auto t0 = Clock::now();
    write_png(out_png, result.view(), png);
    std::printf("wrote %s in %.3f s\n", out_png.c_str(), seconds_since(t0));
  }
  if (!out_exr.empty()) {
    write_exr(out_exr, result.view());
    std::printf("wrote %s\n", out_exr.c_str());
  }

  if (check) {
    const auto t0 = Clock::now();
    const VolumeGrid whole = scene.whole();
    const Raster<RGBA32F> ref = caster.render_serial(whole);
    const Raster<RGBA32F> got = decode(result.view());
    double err = 0;
    for (std::size_t i = 0; i < ref.size().pixels(); ++i) {
      const auto& a = ref.data()[i];
      const auto& b = got.data()[i];
      err = std::max({err, std::fabs(double(a.r) - b.r), std::fabs(double(a.g) - b.g), std::fabs(double(a.b) - b.b),
                      std::fabs(double(a.a) - b.a)});
    }
    const double tol = kVolumeCheckTolerance;
    std::printf("check: single-pass serial render in %.3f s; max |difference| %.3g per channel (tolerance %.0e): %s\n",
                seconds_since(t0), err, tol, err <= tol ? "OK" : "FAILED");
    if (err > tol) return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "radixk-volume: error: %s\n", e.what());
    return 2;
  }
}
