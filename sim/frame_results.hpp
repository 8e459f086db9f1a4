// radixk-run's results without MPI: a frame's statistics aggregated over ranks
// (the same numbers whether the ranks' statistics are reduced with MPI, as
// radixk-run does, or are all in one process, as in radixk-sim's model
// engine), the results record and file (frame_report.hpp describes the file)
// and the printed summary. Header-only.
#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "radixk/config.hpp"
#include "radixk/ktable.hpp"
#include "radixk/types.hpp"
#include "output_check.hpp"

namespace radixk::sim {

constexpr const char* kRunResultsSchema = "radixk-run-results/1";

/// Maxima over ranks of each rank's phase times in one frame (seconds).
struct FramePhases {
  double encode_s = 0, setup_s = 0, rounds_s = 0, redistribute_s = 0, gather_s = 0;
  double frame_s = 0;  ///< encode + composite (barrier to final piece), the slowest rank's
};

/// A frame's statistics over ranks.
struct Aggregate {
  double total_max = 0, compute_sum = 0, wait_sum = 0, redistribute_max = 0, gather_max = 0;
  double L = -1;
  bool balanced = false;
  std::uint64_t bytes_sent = 0, bytes_received = 0, bytes_raw = 0, messages = 0, announcements = 0;
  std::uint64_t restore_bytes = 0;  // --interlace: the restore's share of bytes_sent
  double interlace_max = 0, restore_max = 0;  // --interlace: permuting the input, the restore (max over ranks)
  std::uint64_t blended = 0, copied = 0;
  double measured_imbalance = 1, predicted_imbalance = 1;
  nlohmann::json rounds = nlohmann::json::array();
  FramePhases phases;  // max over ranks of each rank's encode, setup, rounds, redistribution, gather
};

/// One rank's share of a frame's statistics, laid out for element-wise reduction over ranks:
/// `mx` by maximum, `sm` by sum, `cnt` by sum (exact). radixk-run reduces the three with MPI to
/// rank 0; the model engine over its ranks with combine(). finish_aggregate reads the result.
/// Per round r: mx/sm[5r ..] compute, wait, send, redistribute, work; cnt[7r ..] messages,
/// bytes sent, raw, received, redistributed, blended, copied.
struct FrameTally {
  std::size_t rounds = 0;
  std::vector<double> mx, sm;
  std::vector<unsigned long long> cnt;
  // after the rounds: mx/sm total, gather, predicted imbalance (mx), interlace, restore (mx),
  // then the six phases (mx); cnt fold bytes, announcements, participants, restore bytes
  enum : std::size_t { kTotal, kGather, kPredicted, kInterlace, kRestore, kPhases, kDoubles = kPhases + 6 };
  enum : std::size_t { kFold, kAnnouncements, kParticipants, kRestoreBytes, kCounts };
  std::size_t d(std::size_t i) const { return 5 * rounds + i; }
  std::size_t c(std::size_t i) const { return 7 * rounds + i; }
};

/// This rank's tally; `encode_s` is its encode time (--start raster), else 0. `Stats` is the
/// compositor's RankStats.
template <class Stats>
FrameTally tally(const Stats& st, double encode_s) {
  FrameTally t;
  const std::size_t R = t.rounds = st.rounds.size();
  t.mx.assign(t.d(FrameTally::kDoubles), 0);
  t.cnt.assign(t.c(FrameTally::kCounts), 0);
  double redistribute = 0;
  unsigned long long announcements = 0;  // counted on both sides in bytes_*
  for (std::size_t r = 0; r < R; ++r) {
    const auto& rs = st.rounds[r];
    const double v[5] = {rs.compute_s, rs.wait_s, rs.send_s, rs.redistribute_s, static_cast<double>(rs.work)};
    for (std::size_t i = 0; i < 5; ++i) t.mx[5 * r + i] = v[i];
    const unsigned long long n[7] = {rs.messages_sent, rs.bytes_sent, rs.bytes_raw, rs.bytes_received,
                                     rs.redistributed_bytes, rs.blended, rs.copied};
    for (std::size_t i = 0; i < 7; ++i) t.cnt[7 * r + i] = n[i];
    t.mx[t.d(FrameTally::kPredicted)] = std::max(t.mx[t.d(FrameTally::kPredicted)], rs.predicted_imbalance);
    redistribute += rs.redistribute_s;
    announcements += rs.announcements;
  }
  t.mx[t.d(FrameTally::kTotal)] = st.total_s;
  t.mx[t.d(FrameTally::kGather)] = st.gather_s;
  t.mx[t.d(FrameTally::kInterlace)] = st.interlace_s;
  t.mx[t.d(FrameTally::kRestore)] = st.restore_s;
  // Phases: encode, setup (validation, L, box gather), rounds, redistribution, gather, frame.
  const double setup = st.validate_s + st.L_s + st.gather_boxes_s;
  const double ph[6] = {encode_s, setup, std::max(0.0, st.total_s - setup - redistribute), redistribute, st.gather_s,
                        encode_s + st.total_s};
  for (std::size_t i = 0; i < 6; ++i) t.mx[t.d(FrameTally::kPhases + i)] = ph[i];
  t.sm = t.mx;  // the sums use the per-round and total entries only
  t.cnt[t.c(FrameTally::kFold)] = st.fold_bytes;
  t.cnt[t.c(FrameTally::kAnnouncements)] = announcements;
  t.cnt[t.c(FrameTally::kParticipants)] = st.participant ? 1 : 0;
  t.cnt[t.c(FrameTally::kRestoreBytes)] = st.restore_bytes;
  return t;
}

/// Folds another rank's tally into `into` (max, sum, sum).
inline void combine(FrameTally& into, const FrameTally& x) {
  if (x.rounds != into.rounds)
    throw Error("aggregate: a rank ran " + std::to_string(x.rounds) + " rounds, another " +
                std::to_string(into.rounds) + " (every rank must run the same schedule)");
  for (std::size_t i = 0; i < into.mx.size(); ++i) into.mx[i] = std::max(into.mx[i], x.mx[i]);
  for (std::size_t i = 0; i < into.sm.size(); ++i) into.sm[i] += x.sm[i];
  for (std::size_t i = 0; i < into.cnt.size(); ++i) into.cnt[i] += x.cnt[i];
}

/// The frame's statistics from the tally reduced over all ranks and rank 0's own statistics
/// (its L, balancing decision and ks, which every rank shares).
template <class Stats>
Aggregate finish_aggregate(const FrameTally& t, const Stats& rank0) {
  using nlohmann::json;
  Aggregate a;
  const std::size_t R = t.rounds;
  const auto mx = [&](std::size_t i) { return t.mx[t.d(i)]; };
  a.phases = {mx(FrameTally::kPhases), mx(FrameTally::kPhases + 1), mx(FrameTally::kPhases + 2),
              mx(FrameTally::kPhases + 3), mx(FrameTally::kPhases + 4), mx(FrameTally::kPhases + 5)};
  a.total_max = mx(FrameTally::kTotal);
  a.gather_max = mx(FrameTally::kGather);
  a.predicted_imbalance = mx(FrameTally::kPredicted) > 0 ? mx(FrameTally::kPredicted) : 1;
  a.interlace_max = mx(FrameTally::kInterlace);
  a.restore_max = mx(FrameTally::kRestore);
  a.L = rank0.L;
  a.balanced = rank0.balanced;
  const unsigned long long parts = t.cnt[t.c(FrameTally::kParticipants)];
  const auto& cnt = t.cnt;
  double worst_imb = 1;
  for (std::size_t r = 0; r < R; ++r) {
    json jr;
    jr["round"] = r;
    jr["k"] = rank0.ks.size() > r ? rank0.ks[r] : 0;
    jr["compute_max_s"] = t.mx[5 * r];
    jr["compute_sum_s"] = t.sm[5 * r];
    jr["wait_max_s"] = t.mx[5 * r + 1];
    jr["wait_sum_s"] = t.sm[5 * r + 1];
    jr["send_max_s"] = t.mx[5 * r + 2];
    jr["redistribute_max_s"] = t.mx[5 * r + 3];
    const double mean_work = parts > 0 ? t.sm[5 * r + 4] / static_cast<double>(parts) : 0;
    const double imb = mean_work > 0 ? t.mx[5 * r + 4] / mean_work : 1;
    jr["measured_imbalance"] = imb;
    worst_imb = std::max(worst_imb, imb);
    jr["messages"] = cnt[7 * r];
    jr["bytes_sent"] = cnt[7 * r + 1];
    jr["bytes_raw"] = cnt[7 * r + 2];
    jr["bytes_received"] = cnt[7 * r + 3];
    jr["redistributed_bytes"] = cnt[7 * r + 4];
    jr["blended"] = cnt[7 * r + 5];
    jr["copied"] = cnt[7 * r + 6];
    a.compute_sum += t.sm[5 * r];
    a.wait_sum += t.sm[5 * r + 1];
    a.redistribute_max = std::max(a.redistribute_max, t.mx[5 * r + 3]);
    a.messages += cnt[7 * r];
    a.bytes_sent += cnt[7 * r + 1] + cnt[7 * r + 4];
    a.bytes_raw += cnt[7 * r + 2];
    a.bytes_received += cnt[7 * r + 3];
    a.blended += cnt[7 * r + 5];
    a.copied += cnt[7 * r + 6];
    a.rounds.push_back(jr);
  }
  a.bytes_sent += cnt[t.c(FrameTally::kFold)];      // fold
  a.bytes_received += cnt[t.c(FrameTally::kFold)];  // the fold's receiver counts what its sender sent
  a.announcements = cnt[t.c(FrameTally::kAnnouncements)];
  a.restore_bytes = cnt[t.c(FrameTally::kRestoreBytes)];
  a.measured_imbalance = worst_imb;
  return a;
}

/// Every rank's statistics in one process (the model engine): tallied and combined in rank
/// order. `encode_s` is every rank's encode time (0: the frame starts from encoded images).
template <class Stats>
Aggregate aggregate_ranks(const std::vector<Stats>& all, double encode_s) {
  if (all.empty()) throw Error("aggregate: no ranks");
  FrameTally t = tally(all.front(), encode_s);
  for (std::size_t r = 1; r < all.size(); ++r) combine(t, tally(all[r], encode_s));
  return finish_aggregate(t, all.front());
}

/// Whether non-empty [begin, end) ranges, one per rank, tile [0, pixels) (every final pixel owned
/// by exactly one rank). Sorts `ranges`.
inline bool ranges_tile(std::vector<std::pair<unsigned long long, unsigned long long>>& ranges,
                        unsigned long long pixels) {
  ranges.erase(std::remove_if(ranges.begin(), ranges.end(), [](const auto& x) { return x.first >= x.second; }),
               ranges.end());
  std::sort(ranges.begin(), ranges.end());
  unsigned long long at = 0;
  bool ok = true;
  for (const auto& x : ranges) {
    if (x.first != at) ok = false;
    at = x.second;
  }
  return ok && at == pixels;
}

/// --json NAME must end in .json (one document) or .jsonl (JSON Lines).
inline void check_json_name(const std::string& path) {
  if (path.empty()) return;
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext != ".json" && ext != ".jsonl")
    throw Error("--json '" + path + "': name it NAME.json (one JSON document: warm-up frames, repetitions, medians) "
                "or NAME.jsonl (one JSON object per repetition and line)");
}

inline nlohmann::json phases_json(const FramePhases& f, bool gathered) {
  nlohmann::json j;
  j["encode_s"] = f.encode_s;
  j["setup_s"] = f.setup_s;
  j["rounds_s"] = f.rounds_s;
  j["redistribute_s"] = f.redistribute_s;
  j["gather_s"] = gathered ? nlohmann::json(f.gather_s) : nlohmann::json(nullptr);
  return j;
}

inline double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// Medians over the repetitions of total_s, compose_s, each phase and
/// (icet-bench) each of IceT's timers ("icet_" + name); null where no
/// repetition has the number.
inline nlohmann::json medians_json(const nlohmann::json& runs) {
  nlohmann::json m;
  std::map<std::string, std::vector<double>> cols;
  const auto add = [&](const std::string& name, const nlohmann::json& x) {
    if (x.is_number()) cols[name].push_back(x.get<double>());
    else cols[name];
  };
  for (const auto& r : runs) {
    for (const char* key : {"total_s", "compose_s"})
      if (r.contains(key)) add(key, r[key]);
    for (const auto& [group, prefix] : {std::pair<const char*, const char*>{"phases", ""}, {"icet", "icet_"}})
      if (r.contains(group) && r[group].is_object())
        for (auto it = r[group].begin(); it != r[group].end(); ++it) add(prefix + it.key(), it.value());
  }
  m["frames"] = runs.size();
  for (const auto& [name, v] : cols) m[name] = v.empty() ? nlohmann::json(nullptr) : nlohmann::json(median_of(v));
  return m;
}

/// Rewrites the results file atomically (temp file + rename) after every
/// frame: a stopped run keeps what it measured.
inline void write_run_json(const std::string& path, const char* program, const char* version,
                           const nlohmann::json& warmups, const nlohmann::json& runs) {
  std::string text;
  if (std::filesystem::path(path).extension() == ".jsonl") {
    for (const auto& r : runs) text += r.dump() + "\n";
  } else {
    nlohmann::json doc;
    doc["schema"] = kRunResultsSchema;
    doc["program"] = program;
    doc["version"] = version;
    doc["warmup"] = warmups;
    doc["repetitions"] = runs;
    doc["median"] = medians_json(runs);
    bool ok = true;
    for (const auto& r : runs) ok = ok && r.value("ok", false);
    for (const auto& r : warmups) ok = ok && r.value("ok", false);
    doc["ok"] = ok;
    text = doc.dump(1) + "\n";
  }
  write_text_atomically(path, text, "--json");  // temp file + rename; no temp file left on failure
}

inline void print_phases(const nlohmann::json& r) {
  const auto& ph = r["phases"];
  std::printf("  phases (max over ranks): encode %.6f  setup %.6f  rounds %.6f  redistribution %.6f  gather %s s\n",
              ph["encode_s"].get<double>(), ph["setup_s"].get<double>(), ph["rounds_s"].get<double>(),
              ph["redistribute_s"].get<double>(),
              ph["gather_s"].is_null() ? "-" : std::to_string(ph["gather_s"].get<double>()).c_str());
}

inline void print_warmup(const nlohmann::json& r) {
  std::printf("radixk-run  warm-up frame %d (not in the medians): total %.6f s  encode %.6f s\n",
              r["repetition"].get<int>(), r["total_s"].get<double>(), r["phases"]["encode_s"].get<double>());
}

inline void print_medians(const nlohmann::json& runs) {
  const nlohmann::json m = medians_json(runs);
  const auto num = [](const nlohmann::json& x) { return x.is_null() ? -1.0 : x.get<double>(); };
  const auto at = [&](const char* k) { return m.contains(k) ? num(m[k]) : -1.0; };
  std::printf("radixk-run  median of %zu frames: total %.6f s  (encode %.6f  setup %.6f  rounds %.6f  "
              "redistribution %.6f)\n",
              runs.size(), at("total_s"), at("encode_s"), at("setup_s"), at("rounds_s"), at("redistribute_s"));
}

inline nlohmann::json config_json(const std::string& algorithm, const ComposeConfig& cfg, const KTable* table,
                                  const ImageSize& size, int p, const char* format, const std::string& payload,
                                  const std::string& order, std::uint64_t seed, double zoom, int boxes_per_rank,
                                  double empty_fraction) {
  nlohmann::json c;
  c["procs"] = p;
  c["width"] = size.width;
  c["height"] = size.height;
  c["megapixels"] = static_cast<double>(size.pixels()) / (1 << 20);
  c["format"] = format;
  c["algorithm"] = algorithm;
  c["k"] = cfg.k.to_string();
  c["machine_table"] = table ? nlohmann::json(table->name) : nlohmann::json(nullptr);
  c["lb"] = to_string(cfg.balance);
  c["payload"] = payload;
  c["order"] = order;
  c["seed"] = seed;
  c["zoom"] = zoom;
  c["boxes_per_rank"] = boxes_per_rank;
  c["empty_fraction"] = empty_fraction;
  c["summary"] = cfg.to_string();
  return c;
}

inline void print_summary(const nlohmann::json& r) {
  const auto& c = r["config"];
  std::string ks;
  for (const auto& k : r["ks"]) ks += (ks.empty() ? "" : ",") + std::to_string(k.get<int>());
  std::printf("radixk-run  p=%d  %lldx%lld (%.2f MP %s)  %s  k=[%s]  lb=%s%s  payload=%s\n", c["procs"].get<int>(),
              c["width"].get<long long>(), c["height"].get<long long>(), c["megapixels"].get<double>(),
              c["format"].get<std::string>().c_str(), c["algorithm"].get<std::string>().c_str(), ks.c_str(),
              c["lb"].get<std::string>().c_str(), r["balanced"].get<bool>() ? " (balanced)" : "",
              c["payload"].get<std::string>().c_str());
  std::printf("  total %.6f s   O %.3f   compression %.2f   bytes %llu   messages %llu   L %s   imbalance %.3f\n",
              r["total_s"].get<double>(), r["overlap_O"].get<double>(), r["compression_ratio"].get<double>(),
              r["bytes_sent"].get<unsigned long long>(), r["messages"].get<unsigned long long>(),
              r["L"].is_null() ? "-" : std::to_string(r["L"].get<double>()).c_str(),
              r["measured_imbalance"].get<double>());
  if (r.contains("phases")) print_phases(r);
  std::printf("  %-5s %-4s %12s %12s %12s %14s %10s\n", "round", "k", "compute max", "wait max", "redist max",
              "bytes", "imbalance");
  for (const auto& rr : r["rounds"])
    std::printf("  %-5d %-4d %12.6f %12.6f %12.6f %14llu %10.3f\n", rr["round"].get<int>(), rr["k"].get<int>(),
                rr["compute_max_s"].get<double>(), rr["wait_max_s"].get<double>(),
                rr["redistribute_max_s"].get<double>(), rr["bytes_sent"].get<unsigned long long>(),
                rr["measured_imbalance"].get<double>());
  if (r.contains("check_max_abs_error"))
    std::printf("  check: max abs error %.3g (tolerance %.3g) %s\n", r["check_max_abs_error"].get<double>(),
                r["check_tolerance"].get<double>(), r["ok"].get<bool>() ? "PASS" : "FAIL");
}

/// Files a frame's record `r` with its verdict `ok`: printed (unless `quiet`) and appended to the
/// warm-up frames or the repetitions. Returns `ok`.
inline bool file_record(nlohmann::json& r, bool ok, bool warm, bool quiet, nlohmann::json& warmups,
                        nlohmann::json& runs) {
  r["ok"] = ok;
  if (warm) {
    if (!quiet) print_warmup(r);
    warmups.push_back(r);
  } else {
    if (!quiet) print_summary(r);
    runs.push_back(r);
  }
  return ok;
}

}  // namespace radixk::sim
