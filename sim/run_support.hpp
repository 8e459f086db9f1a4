// Support for radixk-run: invariant checks, the serial
// reference check, output files. Included by the one translation unit that
// is built per MPI flavour, so it may use MPI.
#pragma once

#include <mpi.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "radixk/config.hpp"
#include "radixk/imageio.hpp"
#include "radixk/ktable_json.hpp"
#include "radixk/models/camera.hpp"
#include "radixk/models/raycast.hpp"
#include "radixk/models/synthetic.hpp"
#include "radixk/models/volume_cli.hpp"
#include "radixk/mpi/compose.hpp"
#include "radixk/mpi/mpi_util.hpp"
#include "radixk/raster.hpp"
#include "radixk/visibility_order.hpp"
#include "output_check.hpp"
#include "frame_report.hpp"
#include "run_config.hpp"

namespace radixk::sim {

/// Every final pixel owned by exactly one rank: gathers the (begin, end) of
/// every rank's final piece to rank 0 and checks they tile the image. Rank
/// 0 holds p pairs for this check only.
inline bool check_ownership(MPI_Comm comm, const PixelRange& mine, const ImageSize& size) {
  int p = 1, rank = 0;
  MPI_Comm_size(comm, &p);
  MPI_Comm_rank(comm, &rank);
  unsigned long long m[2] = {mine.begin, mine.end};
  std::vector<unsigned long long> all(rank == 0 ? 2 * static_cast<std::size_t>(p) : 0);
  RADIXK_MPI(MPI_Gather(m, 2, MPI_UNSIGNED_LONG_LONG, all.data(), 2, MPI_UNSIGNED_LONG_LONG, 0, comm));
  int ok = 1;
  if (rank == 0) {
    std::vector<std::pair<unsigned long long, unsigned long long>> r;
    for (int i = 0; i < p; ++i) r.emplace_back(all[2 * i], all[2 * i + 1]);
    ok = ranges_tile(r, size.pixels()) ? 1 : 0;
  }
  RADIXK_MPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  return ok != 0;
}

/// Largest difference between `img` and the serial reference composite of
/// the same synthetic inputs, regenerated here one raster at a time (the
/// obvious front-to-back per-pixel loop). In the format's units: float
/// channels, 8-bit steps, or exact for z.
template <class F>
double check_against_reference(const Raster<F>& img, const models::SyntheticParams& sp, const VisibilityOrder& order) {
  Raster<F> acc = models::raster_for_rank<F>(sp, order.rank_at(0));
  Raster<F> next;
  for (int pos = 1; pos < sp.p; ++pos) {
    models::raster_for_rank<F>(sp, order.rank_at(pos), next);
    for (std::size_t i = 0; i < acc.size().pixels(); ++i) acc.data()[i] = F::composite(acc.data()[i], next.data()[i]);
  }
  return max_abs_difference(acc, img);
}

/// Largest per-channel difference between `img` and the single-pass serial
/// render of the whole volume (what radixk-volume --check compares with).
/// Rank 0 only: it holds the whole volume and one raster for this.
inline double check_against_volume(const Raster<RGBA32F>& img, const models::VolumeScene& scene,
                                   const models::Camera& camera, double step) {
  const models::RayCaster caster(camera, scene.tf, step);
  const Raster<RGBA32F> ref = caster.render_serial(scene.whole());
  return max_abs_difference(ref, img);
}

/// Float: 1e-6 per channel. 8-bit: the tree groups "over" differently from
/// the sequential loop and each 8-bit over rounds once, so one step per
/// level of the tree plus one. Z: exact (nearest wins in any grouping).
template <class F>
double check_tolerance(int p) {
  if constexpr (std::is_same<F, RGBA8>::value) {
    int levels = 0;
    while ((1 << levels) < p) ++levels;
    return levels + 1;
  } else if constexpr (std::is_same<F, RGBAZ32F>::value) {
    (void)p;
    return 0.0;
  } else {
    (void)p;
    return 1e-6;
  }
}

template <class F>
void write_output(const std::string& path, const Raster<F>& img) {
  if (std::filesystem::path(path).extension() == ".png") write_png(path, img);
  else write_exr(path, img);
}

/// Gathers every rank's phase intervals to rank 0 and writes (appends for
/// repetition > 0) the CSV atomically. Rank 0 holds all events: meant for
/// timelines of tens to hundreds of ranks.
inline void write_phase_log(MPI_Comm comm, const std::string& path, const mpi::RankStats& st, int repetition,
                            double encode_s) {
  int p = 1, rank = 0;
  MPI_Comm_size(comm, &p);
  MPI_Comm_rank(comm, &rank);
  std::vector<double> mine;
  // Encoding precedes compose on every rank: an interval ending where compose begins.
  const double t_begin = st.events.empty() ? 0.0 : st.events.front().t0;
  mine.insert(mine.end(), {-1.0, -1.0, t_begin - encode_s, t_begin});
  for (const auto& e : st.events)
    mine.insert(mine.end(), {static_cast<double>(static_cast<int>(e.phase)), static_cast<double>(e.round), e.t0, e.t1});
  int n = static_cast<int>(mine.size());
  std::vector<int> counts(rank == 0 ? static_cast<std::size_t>(p) : 0), displs;
  RADIXK_MPI(MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm));
  std::vector<double> all;
  if (rank == 0) {
    displs.resize(static_cast<std::size_t>(p));
    long long total = 0;
    for (int i = 0; i < p; ++i) {
      displs[static_cast<std::size_t>(i)] = static_cast<int>(total);
      total += counts[static_cast<std::size_t>(i)];
    }
    all.resize(static_cast<std::size_t>(total));
  }
  RADIXK_MPI(MPI_Gatherv(mine.data(), n, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, 0, comm));
  if (rank != 0) return;
  {
    std::ostringstream f;
    if (repetition > 0) {
      std::ifstream old(path);
      f << old.rdbuf();
    } else {
      f << "repetition,rank,phase,round,start_s,end_s\n";
    }
    for (int r = 0; r < p; ++r)
      for (int i = 0; i < counts[static_cast<std::size_t>(r)]; i += 4) {
        const double* e = &all[static_cast<std::size_t>(displs[static_cast<std::size_t>(r)] + i)];
        const char* name = e[0] < 0 ? "encode" : mpi::phase_name(static_cast<mpi::Phase>(static_cast<int>(e[0])));
        char line[160];
        std::snprintf(line, sizeof line, "%d,%d,%s,%d,%.9g,%.9g\n", repetition, r, name, static_cast<int>(e[1]), e[2],
                      e[3]);
        f << line;
      }
    write_text_atomically(path, f.str(), "--phase-log");
  }
}

}  // namespace radixk::sim
