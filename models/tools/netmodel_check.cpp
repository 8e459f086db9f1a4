// radixk-netmodel-check: times the k-way exchange pattern (exchange_pattern.hpp) with the
// network model and, with --smpi, under smpirun on the project's platform, and compares
// per-message arrival times and per-rank round end times (docs/netmodel.md). Prints one JSON
// object. With --max-median / --max-p95 / --max-worst it exits 1 when an error exceeds the bound.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <unistd.h>

#include "exchange_pattern.hpp"
#include "radixk/models/netmodel.hpp"
#include "radixk/platforms/machine.hpp"

namespace rp = radixk::platforms;
namespace rm = radixk::models;
namespace nc = radixk::netcheck;

namespace {

struct Times {
  std::map<std::tuple<int, int, int>, double> arrival;  // (round, src, dst) -> s
  std::map<std::pair<int, int>, double> round_end;      // (rank, round) -> s
};

/// The pattern through the model: a rank starts round i when its round i-1 messages (sent and
/// received) are done; a message starts when both its ends have started the round.
Times run_model(rm::NetTopology& topo, int p, int k, long bytes, bool unequal, const rm::NetModelOptions& opt,
                rm::NetModelStats& stats) {
  Times t;
  rm::NetSim sim(topo, opt);
  std::vector<std::vector<nc::RoundOf>> plan(static_cast<std::size_t>(p));
  for (int r = 0; r < p; ++r) plan[static_cast<std::size_t>(r)] = nc::rounds_of(r, p, k, bytes);
  const int nrounds = static_cast<int>(plan[0].size());
  std::vector<int> cur(static_cast<std::size_t>(p), 0), left(static_cast<std::size_t>(p), 0);
  struct F {
    int round, src, dst;
  };
  std::vector<F> flows;
  // A rank is 'started' in round cur[r] from when it posts that round until it finishes it.
  std::vector<char> started(static_cast<std::size_t>(p), 0);
  auto begin = [&](int r, double now) {
    started[static_cast<std::size_t>(r)] = 1;
    const auto& rd = plan[static_cast<std::size_t>(r)][static_cast<std::size_t>(cur[static_cast<std::size_t>(r)])];
    const int round = cur[static_cast<std::size_t>(r)];
    left[static_cast<std::size_t>(r)] += 2 * (rd.kk - 1);
    for (int j = 1; j < rd.kk; ++j) {
      const int q = rd.peer((rd.pos + j) % rd.kk);
      if (cur[static_cast<std::size_t>(q)] != round || !started[static_cast<std::size_t>(q)]) continue;
      for (const auto& [s, d] : {std::pair{r, q}, std::pair{q, r}}) {
        sim.post(s, d, static_cast<double>(nc::message_bytes(rd.piece, unequal, round, s, d)), now);
        flows.push_back({round, s, d});
      }
    }
  };
  if (nrounds > 0)
    for (int r = 0; r < p; ++r) begin(r, 0.0);
  std::vector<rm::NetSim::Completion> done;
  while (sim.step(done)) {
    std::vector<int> finished;
    for (const auto& c : done) {
      const F& f = flows[c.flow];
      t.arrival[{f.round, f.src, f.dst}] = c.time;
      for (const int r : {f.src, f.dst})
        if (--left[static_cast<std::size_t>(r)] == 0) finished.push_back(r);
    }
    for (const int r : finished) {
      t.round_end[{r, cur[static_cast<std::size_t>(r)]}] = sim.now();
      started[static_cast<std::size_t>(r)] = 0;
      if (++cur[static_cast<std::size_t>(r)] < nrounds) begin(r, sim.now());
    }
  }
  stats = sim.stats();
  return t;
}

std::string quote(const std::string& s) { return "'" + s + "'"; }

Times run_smpi(const rp::Machine& m, int p, int k, long bytes, bool unequal, const std::string& program,
               const std::string& dir, double& wall) {
  const rp::RunFiles f = rp::write_run_files(m, p, dir);
  std::string cmd = "cd " + quote(f.dir) + " &&";
  for (const auto& [key, v] : f.env) cmd += " " + key + "=" + quote(v);
  std::vector<std::string> args{std::to_string(k), std::to_string(bytes), unequal ? "unequal" : "equal"};
  auto argv = rp::smpirun_command(f, program, args);
  argv.insert(argv.end() - static_cast<long>(args.size()) - 1, "--log=root.thres:critical");
  for (const auto& a : argv) cmd += " " + quote(a);
  cmd += " 2>&1";
  const auto t0 = std::chrono::steady_clock::now();
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run " + cmd);
  Times t;
  std::string all;
  std::array<char, 512> line{};
  while (std::fgets(line.data(), line.size(), pipe)) {
    int round = 0, a = 0, b = 0;
    long n = 0;
    double time = 0;
    if (std::sscanf(line.data(), "M %d %d %d %ld %lf", &round, &a, &b, &n, &time) == 5)
      t.arrival[{round, a, b}] = time;
    else if (std::sscanf(line.data(), "R %d %d %lf", &a, &round, &time) == 3)
      t.round_end[{a, round}] = time;
    else if (all.size() < 4000)
      all += line.data();
  }
  const int status = pclose(pipe);
  wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (status != 0) throw std::runtime_error("smpirun failed (status " + std::to_string(status) + "): " + cmd + "\n" + all);
  std::filesystem::remove_all(dir);
  return t;
}

struct Summary {
  double median = 0, p95 = 0, worst = 0;
  std::size_t n = 0;
};
Summary summarize(std::vector<double> e) {
  Summary s;
  s.n = e.size();
  if (e.empty()) return s;
  std::sort(e.begin(), e.end());
  auto q = [&](double f) { return e[std::min(e.size() - 1, static_cast<std::size_t>(std::ceil(f * e.size())) - (f > 0 ? 1 : 0))]; };
  s.median = q(0.5);
  s.p95 = q(0.95);
  s.worst = e.back();
  return s;
}
std::string json(const Summary& s) {
  std::ostringstream o;
  o.precision(4);
  o << "{\"median\": " << s.median << ", \"p95\": " << s.p95 << ", \"worst\": " << s.worst << ", \"n\": " << s.n << "}";
  return o.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Times a k-way exchange pattern with the network model and (--smpi) under SMPI, and compares them"};
  std::string machine_name = "intrepid", sizes = "equal", program, workdir;
  int p = 64, k = 4;
  long bytes = 1 << 20;
  bool smpi = false, on_start = false;
  std::vector<double> fractions{0.05};
  std::vector<double> max_median, max_p95, max_worst;
  app.add_option("--machine", machine_name, "machine name or JSON file")->capture_default_str();
  app.add_option("--procs,-p", p, "ranks")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--k,-k", k, "group size (each round: the largest factor of what is left, at most k)")
      ->capture_default_str()
      ->check(CLI::Range(2, 1 << 20));
  app.add_option("--bytes", bytes, "bytes per rank before round 0 (a round-0 message is bytes / k)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--sizes", sizes, "equal pieces, or unequal (0.25x to 1.75x, hashed)")
      ->capture_default_str()
      ->check(CLI::IsMember({"equal", "unequal"}));
  app.add_option("--resolve-fraction", fractions,
                 "model: re-solve after this fraction of flows changed (0: every event); several values are each "
                 "compared with the same SMPI run")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--solve-on-start", on_start, "model: also re-solve whenever flows start");
  bool per_component = false;
  app.add_flag("--component-resolve", per_component, "model: also apply the fraction per connected component");
  std::string dump;
  app.add_option("--dump", dump, "with --smpi: write every message (round src dst bytes smpi_s model_s) of the first fraction here");
  app.add_flag("--smpi", smpi, "also run the pattern under smpirun and compare");
  app.add_option("--program", program, "the SMPI exchange program (default: the one built with this tool)");
  app.add_option("--workdir", workdir, "folder for the SMPI run files (default: a temporary folder)");
  const char* per = " (needs --smpi; one value for every --resolve-fraction, or one per fraction)";
  app.add_option("--max-median", max_median, std::string("exit 1 if a median round-end error exceeds this") + per);
  app.add_option("--max-p95", max_p95, std::string("exit 1 if a 95th percentile round-end error exceeds this") + per);
  app.add_option("--max-worst", max_worst, std::string("exit 1 if a worst round-end error exceeds this") + per);
  CLI11_PARSE(app, argc, argv);
  try {
    if (!smpi && (!max_median.empty() || !max_p95.empty() || !max_worst.empty()))
      throw std::invalid_argument("--max-median, --max-p95 and --max-worst compare with SMPI: add --smpi");
    for (const auto* b : {&max_median, &max_p95, &max_worst})
      if (b->size() > 1 && b->size() != fractions.size())
        throw std::invalid_argument("--max-median, --max-p95, --max-worst: give one value, or one per --resolve-fraction (" +
                                    std::to_string(fractions.size()) + ")");
    auto bound = [&](const std::vector<double>& b, std::size_t i) { return b.empty() ? -1.0 : b.size() == 1 ? b[0] : b[i]; };
    const rp::Machine m = rp::load_machine(machine_name);
    const rp::Allocation alloc = rp::allocate(m, p);
    nc::round_factors(p, k);  // refuse a bad p before any work
    std::ostringstream out;
    out.precision(6);
    out << "{\"machine\": \"" << m.name << "\", \"procs\": " << p << ", \"k\": " << k << ", \"bytes\": " << bytes
        << ", \"first_message_bytes\": " << nc::rounds_of(0, p, k, bytes).front().piece << ", \"sizes\": \"" << sizes
        << "\", \"solve_on_start\": " << (on_start ? "true" : "false")
        << ", \"component_resolve\": " << (per_component ? "true" : "false");
    Times ref;
    if (smpi) {
#ifdef RADIXK_NETMODEL_EXCHANGE
      if (program.empty()) program = RADIXK_NETMODEL_EXCHANGE;
#endif
      if (program.empty()) throw std::runtime_error("--program: path of the SMPI exchange program is required");
      if (workdir.empty())
        workdir = (std::filesystem::temp_directory_path() /
                   ("radixk-netcheck-" + m.name + "-" + std::to_string(p) + "-" + std::to_string(k) + "-" +
                    std::to_string(bytes) + "-" + sizes + "-" + std::to_string(::getpid())))
                      .string();
      double smpi_wall = 0;
      ref = run_smpi(m, p, k, bytes, sizes == "unequal", program, workdir, smpi_wall);
      double makespan_smpi = 0;
      for (const auto& [key, v] : ref.round_end) makespan_smpi = std::max(makespan_smpi, v);
      out << ", \"smpi_wall_s\": " << smpi_wall << ", \"smpi_makespan_s\": " << makespan_smpi;
    }
    out << ", \"model\": [";
    int rc = 0;
    for (std::size_t i = 0; i < fractions.size(); ++i) {
      rm::NetTopology topo(m, alloc);
      rm::NetModelOptions opt;
      opt.resolve_fraction = fractions[i];
      opt.solve_on_start = on_start;
      opt.component_resolve = per_component;
      rm::NetModelStats stats;
      const auto t0 = std::chrono::steady_clock::now();
      const Times model = run_model(topo, p, k, bytes, sizes == "unequal", opt, stats);
      const double model_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      double makespan_model = 0;
      for (const auto& [key, v] : model.round_end) makespan_model = std::max(makespan_model, v);
      out << (i ? ", " : "") << "{\"resolve_fraction\": " << fractions[i] << ", \"wall_s\": " << model_wall
          << ", \"makespan_s\": " << makespan_model << ", \"flows\": " << stats.flows << ", \"solves\": " << stats.solves
          << ", \"solved_flows\": " << stats.solved_flows << ", \"solved_flow_entries\": " << stats.solved_flow_entries << ", \"stalled_starts\": " << stats.stalled_starts << ", \"local_solves\": " << stats.local_solves;
      if (smpi) {
        if (ref.round_end.size() != model.round_end.size() || ref.arrival.size() != model.arrival.size())
          throw std::runtime_error("SMPI reported " + std::to_string(ref.arrival.size()) + " messages and " +
                                   std::to_string(ref.round_end.size()) + " round ends, the model " +
                                   std::to_string(model.arrival.size()) + " and " +
                                   std::to_string(model.round_end.size()));
        std::vector<double> e_end, e_msg;
        for (const auto& [key, v] : ref.round_end) e_end.push_back(std::abs(model.round_end.at(key) - v) / v);
        for (const auto& [key, v] : ref.arrival) e_msg.push_back(std::abs(model.arrival.at(key) - v) / v);
        const Summary se = summarize(e_end), sm = summarize(e_msg);
        if (!dump.empty() && i == 0) {
          std::ofstream d(dump);
          d.precision(12);
          for (const auto& [key, v] : ref.arrival)
            d << std::get<0>(key) << " " << std::get<1>(key) << " " << std::get<2>(key) << " "
              << nc::message_bytes(nc::rounds_of(std::get<1>(key), p, k, bytes)[static_cast<std::size_t>(std::get<0>(key))].piece,
                                   sizes == "unequal", std::get<0>(key), std::get<1>(key), std::get<2>(key))
              << " " << v << " " << model.arrival.at(key) << "\n";
        }
        out << ", \"round_end_error\": " << json(se) << ", \"arrival_error\": " << json(sm);
        const double bm = bound(max_median, i), bp = bound(max_p95, i), bw = bound(max_worst, i);
        if ((bm >= 0 && se.median > bm) || (bp >= 0 && se.p95 > bp) || (bw >= 0 && se.worst > bw)) {
          out << ", \"bound_exceeded\": true";
          rc = 1;
        }
      }
      out << "}";
    }
    out << "]}";
    std::cout << out.str() << std::endl;
    return rc;
  } catch (const std::exception& e) {
    std::cerr << "radixk-netmodel-check: " << e.what() << "\n";
    return 2;
  }
}
