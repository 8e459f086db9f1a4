// radixk-run's per-frame breakdown and its results file.
//
// A frame is timed from a barrier to the rank's final piece; per rank it is
// encode (--start raster: the framebuffer run-length encoded inside the
// boxes), setup (input validation, measuring L, the box gather when
// balancing), rounds (the fold and the rounds' exchanges and composites),
// redistribution (balancing's moves to the global partition) and, when the
// image is gathered, gather (to rank 0; after the frame, not in total_s).
// Each phase is reported as its maximum over ranks.
//
// --json NAME.json holds one JSON document:
//   {"schema": "radixk-run-results/1", "program", "version",
//    "warmup": [record per warm-up frame], "repetitions": [record per frame],
//    "median": {"total_s", "encode_s", ...}, "ok"}
// --json NAME.jsonl holds one record per line, the repetitions only (the
// format the sweeps read; warm-up frames are in the .json document and on
// the terminal). What needs no MPI (the aggregation over ranks, the file,
// the summary) is in frame_results.hpp, shared with radixk-sim's model
// engine; this file adds the CPU sample of the ranks of an mpirun job.
#pragma once

#include <mpi.h>
#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "radixk/mpi/mpi_util.hpp"

#include "frame_results.hpp"
#include "output_check.hpp"

namespace radixk::sim {

using ReduceFn = void (*)(const void*, void*, int, MPI_Datatype, MPI_Op, MPI_Comm);

/// This process's CPU time and context switches (getrusage). Meaningful
/// with one process per rank (mpirun), not under SMPI (one process).
struct CpuSample {
  double cpu_s = 0;
  long voluntary = 0, involuntary = 0, minor_faults = 0;
  static CpuSample now() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    CpuSample c;
    c.cpu_s = static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
              1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    c.voluntary = u.ru_nvcsw;
    c.involuntary = u.ru_nivcsw;
    c.minor_faults = u.ru_minflt;
    return c;
  }
};

/// CPU used by every rank during one frame (from `before` to now), summed
/// over ranks (to rank 0): with p ranks on fewer cores, cpu_sum_s near p x
/// the frame's wall time means the waiting ranks spin; voluntary context
/// switches count the times a rank gave up the CPU (a sleep or a yield
/// that let another run); minor page faults count pages touched for the
/// first time (buffers reused across frames: few after the warm-up).
inline nlohmann::json cpu_json(MPI_Comm comm, const CpuSample& before, ReduceFn reduce) {
  const CpuSample after = CpuSample::now();
  const double v[4] = {after.cpu_s - before.cpu_s, static_cast<double>(after.voluntary - before.voluntary),
                       static_cast<double>(after.involuntary - before.involuntary),
                       static_cast<double>(after.minor_faults - before.minor_faults)};
  double s[4];
  reduce(v, s, 4, MPI_DOUBLE, MPI_SUM, comm);
  nlohmann::json j;
  j["cpu_sum_s"] = s[0];
  j["voluntary_switches"] = s[1];
  j["involuntary_switches"] = s[2];
  j["minor_page_faults"] = s[3];
  return j;
}

}  // namespace radixk::sim
