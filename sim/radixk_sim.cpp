// radixk-sim: runs radixk-run under SimGrid SMPI on a modelled machine.
//
//   radixk-sim --machine intrepid --procs 32768 --megapixels 64 --k auto --lb auto --payload modeled
//
// It resolves the machine (built-in name or JSON file), writes the platform,
// hostfile and SMPI options into a run folder, derives the per-kernel
// compute costs from the host calibration and the machine's CPU, checks the
// limits SMPI runs into at scale (memory maps, open files, memory) and says
// how to fix them, runs smpirun with the scale options, and prints a summary
// and writes the run's JSON. Options it does not know are passed to
// radixk-run (see radixk-run --help). With --engine model the same options,
// costs and results come from the model engine in this process instead of
// smpirun (model_run.hpp): no SimGrid, seconds where SMPI takes minutes.
#include <sys/resource.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "radixk/ktable_json.hpp"
#include "radixk/models/cost_model.hpp"
#include "radixk/models/cost_model_machine.hpp"
#include "radixk/platforms/machine.hpp"
#include "radixk/types.hpp"
#include "model_run.hpp"
#include "output_check.hpp"
#include "sim_limits.hpp"
#include "smpi_failure.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string run_program_path() {
  for (const char* p : {RADIXK_RUN_SMPI_BUILD_PATH, RADIXK_RUN_SMPI_INSTALL_PATH})
    if (fs::exists(p)) return p;
  throw radixk::Error(std::string("libradixk-run-smpi.so not found (looked at ") + RADIXK_RUN_SMPI_BUILD_PATH + " and " +
                      RADIXK_RUN_SMPI_INSTALL_PATH + "); build the target radixk-run-smpi");
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs argv with env additions; stdout goes through, stderr to `log` and
// through. Returns the exit status (128 + signal when killed).
int run_command(const std::vector<std::string>& argv, const std::vector<std::pair<std::string, std::string>>& env,
                const std::string& log) {
  std::string cmd;
  for (const auto& [k, v] : env) cmd += k + "=" + shell_quote(v) + " ";
  for (const auto& a : argv) cmd += shell_quote(a) + " ";
  cmd += "2> >(tee " + shell_quote(log) + " >&2)";
  const std::string full = "bash -c " + shell_quote(cmd);
  const int rc = std::system(full.c_str());
  if (rc == -1) return 127;
  if (WIFEXITED(rc)) return WEXITSTATUS(rc);
  if (WIFSIGNALED(rc)) return 128 + WTERMSIG(rc);
  return 1;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The machine's target_k_table must name a table radixk-run will find: a
// built-in one, or one of a --ktable file with several tables (a file with
// one table is used as it is). Checked here, before smpirun.
void check_target_k_table(const radixk::platforms::Machine& m, const std::vector<std::string>& args) {
  if (m.target_k_table.empty()) return;
  std::string ktable_file;
  for (std::size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == "--ktable") ktable_file = args[i + 1];
  radixk::sim::check_input_file(ktable_file, "--ktable");
  const std::vector<radixk::KTable> tables =
      ktable_file.empty() ? radixk::builtin_ktables() : radixk::load_ktables_json_file(ktable_file);
  if (!ktable_file.empty() && tables.size() == 1) return;
  std::string names;
  for (const auto& t : tables) {
    if (t.name == m.target_k_table) return;
    names += (names.empty() ? "" : ", ") + t.name;
  }
  throw radixk::Error("machine file " + m.file + ": at /target_k_table: expected the name of a target-k table " +
                      (ktable_file.empty() ? std::string("built into radixk") : "of --ktable " + ktable_file) + " (" +
                      names + "), got \"" + m.target_k_table +
                      "\". Name one of those, or give --ktable FILE holding that table.");
}

// A run folder in use: created by this process (default folder: a new name,
// made with mkdir, which fails if it exists), and locked for the run
// (RUN/radixk-sim.lock holds the pid). A folder locked by a live process is
// refused; a stale lock (its process gone) is taken over.
struct RunFolderLock {
  std::string path;
  RunFolderLock() = default;
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;
  ~RunFolderLock() {
    if (!path.empty()) ::unlink(path.c_str());
  }
  void take(const std::string& dir) {
    const std::string lock = dir + "/radixk-sim.lock";
    for (int attempt = 0; attempt < 2; ++attempt) {
      const int fd = ::open(lock.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
      if (fd >= 0) {
        const std::string pid = std::to_string(static_cast<long>(::getpid())) + "\n";
        if (::write(fd, pid.data(), pid.size()) < 0) { /* the lock exists; its content is informative */ }
        ::close(fd);
        path = lock;
        return;
      }
      if (errno != EEXIST)
        throw radixk::Error("--run-dir '" + dir + "': cannot create " + lock + " (" + std::strerror(errno) +
                            "); choose a folder you can write to");
      long other = 0;
      std::ifstream(lock) >> other;
      if (other > 0 && (::kill(static_cast<pid_t>(other), 0) == 0 || errno == EPERM))
        throw radixk::Error("--run-dir '" + dir + "': another radixk-sim (pid " + std::to_string(other) +
                            ") is running in this folder; give each run its own --run-dir (or none: the default "
                            "folder is unique)");
      ::unlink(lock.c_str());  // stale: its process is gone
    }
    throw radixk::Error("--run-dir '" + dir + "': could not take " + lock + "; remove it if no run uses the folder");
  }
};

// A new folder runs/<machine>-p<P>-<time>[-N], created exclusively.
std::string make_default_run_dir(const std::string& machine, int procs) {
  char stamp[32];
  const std::time_t t = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&t));
  const std::string base = "runs/" + machine + "-p" + std::to_string(procs) + "-" + stamp;
  std::error_code ec;
  fs::create_directories("runs", ec);
  if (ec) throw radixk::Error("cannot create the folder runs/ here (" + ec.message() + "); give --run-dir");
  for (int n = 1; n < 10000; ++n) {
    const std::string dir = n == 1 ? base : base + "-" + std::to_string(n);
    if (fs::create_directory(dir, ec)) return dir;  // mkdir: exactly one process creates it
    if (ec) throw radixk::Error("cannot create the run folder " + dir + " (" + ec.message() + "); give --run-dir");
  }
  throw radixk::Error("no free run folder name under " + base + "-N; clean up runs/ or give --run-dir");
}

// radixk-run's own option check, before the simulation: the program's parser
// in --validate-only mode on one simulated rank, validating for `procs`.
// Returns radixk-run's messages (empty when the options are valid).
std::string validate_run_options(const radixk::platforms::RunFiles& files, const std::string& program,
                                 std::vector<std::string> args, int procs, const std::string& log) {
  args.insert(args.end(), {"--validate-only", "--validate-procs", std::to_string(procs)});
  // One host of the machine's speed, not the machine's network: the check costs the same for any
  // platform size (a big torus takes seconds to build).
  radixk::platforms::RunFiles one = files;
  one.allocation.procs = 1;
  one.platform_path = files.dir + "/validate-platform.xml";
  one.hostfile_path = files.dir + "/validate-hostfile";
  std::ofstream(one.platform_path) << "<?xml version='1.0'?>\n<!DOCTYPE platform SYSTEM "
                                      "\"https://simgrid.org/simgrid.dtd\">\n<platform version=\"4.1\">\n"
                                      "  <zone id=\"validate\" routing=\"Full\"><host id=\"node-0\" speed=\"1Gf\"/>"
                                      "</zone>\n</platform>\n";
  std::ofstream(one.hostfile_path) << "node-0\n";
  std::vector<std::string> cmd = radixk::platforms::smpirun_command(one, program, args);
  std::string line;
  for (const auto& a : cmd) line += shell_quote(a) + " ";
  line += ">/dev/null 2>" + shell_quote(log);
  const int rc = std::system(("bash -c " + shell_quote(line)).c_str());
  if (rc != -1 && WIFEXITED(rc) && WEXITSTATUS(rc) == 0) return "";
  std::string own;
  std::istringstream lines(read_file(log));
  for (std::string l; std::getline(lines, l);)
    if (!l.empty() && l[0] != '[' && l.rfind("Execution failed", 0) != 0)  // not SimGrid's
      own += "\n  " + l;
  if (own.empty()) own = "\n  (no message from radixk-run; see " + log + ")";
  return own;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"radixk-sim: run radixk-run under SimGrid SMPI (or the model engine) on a modelled machine"};
  std::string machine_name, run_dir, calibration, json_out, format = "rgba32f", payload = "real", engine = "smpi";
  int procs = 0, ranks_per_node = 0;
  std::uint64_t placement_seed = 0;
  bool trace = false, dry_run = false, no_costs = false, no_limit_check = false, verbose = false;
  std::string placement;
  app.add_option("--machine", machine_name, "intrepid, jaguar, eureka, lens, or a machine JSON file")->required();
  app.add_option("--procs", procs, "number of ranks (virtual processes)")->required();
  app.add_option("--run-dir", run_dir, "folder for platform, hostfile, options, logs and results (default runs/<machine>-p<P>-<time>)");
  app.add_option("--calibration", calibration, "host calibration JSON (default: the shipped one)");
  app.add_option("--json", json_out,
                 "also copy the run's results here: NAME.json one JSON document (repetitions and medians), "
                 "NAME.jsonl one JSON object per repetition and line");
  app.add_option("--format", format, "pixel format (passed on; selects the cost figures)");
  app.add_option("--payload", payload,
                 "real (pixels composited, checkable) or modeled (indices only, for scale); default real, with "
                 "--engine model modeled (the only one it has)");
  app.add_option("--engine", engine,
                 "smpi (default): radixk-run under SimGrid SMPI, the reference; model: the round engine for all "
                 "ranks in this process on the network model (models/netmodel.hpp), seconds instead of minutes, "
                 "modeled payload only");
  app.add_option("--ranks-per-node", ranks_per_node, "override the machine's ranks per node")
      ->check(radixk::sim::count_validator());
  app.add_option("--placement", placement,
                 "override the machine's placement: block, cyclic, scattered, or a Blue Gene/P mapping order "
                 "(a permutation of XYZT such as TXYZ, fastest first)");
  app.add_option("--placement-seed", placement_seed, "seed of a scattered placement")
      ->check(radixk::sim::whole_number_validator());
  app.add_flag("--trace", trace, "write SimGrid's Paje trace and radixk's per-rank phase log into the run folder");
  app.add_flag("--no-costs", no_costs, "charge no compute time (communication only)");
  app.add_flag("--no-limit-check", no_limit_check, "skip the memory-map / file / memory checks");
  app.add_flag("--verbose", verbose, "show SimGrid's informational messages");
  app.add_flag("--dry-run", dry_run, "write the run folder and print the command, do not run it");
  double resolve_fraction = -1;
  app.add_option("--model-resolve-fraction", resolve_fraction,
                 "model engine: re-solve the max-min shares when the flows started or ended since the last solve "
                 "reach this fraction of those active then (default 0.05, the validated one; 0: at every event, "
                 "as SimGrid; larger: faster, less exact, docs/netmodel.md)");
  std::vector<std::string> extra_cfg;
  app.add_option("--cfg", extra_cfg,
                 "extra SimGrid option KEY:VALUE, after the machine's (repeatable; e.g. surf/precision:1e-9 "
                 "for SimGrid's own solver precision)");
  app.allow_extras();
  CLI11_PARSE(app, argc, argv);
  try {
    if (engine != "smpi" && engine != "model")
      throw radixk::Error("--engine '" + engine + "': use smpi (SimGrid SMPI, the default) or model (the model engine)");
    const bool model = engine == "model";
    if (model) {
      // What only SMPI does, refused before anything is written.
      if (app.count("--payload") > 0 && payload != "modeled")
        throw radixk::Error("--payload " + payload + ": the model engine composites indices only (--payload "
                            "modeled); use --engine smpi for real pixels");
      payload = "modeled";
      if (trace)
        throw radixk::Error("--trace writes SimGrid's Paje trace, which the model engine does not make; use "
                            "--engine smpi");
      if (!extra_cfg.empty())
        throw radixk::Error("--cfg sets SimGrid options, which the model engine does not read; use --engine smpi");
      if (app.count("--model-resolve-fraction") > 0 && !(resolve_fraction >= 0 && std::isfinite(resolve_fraction)))
        throw radixk::Error("--model-resolve-fraction " + std::to_string(resolve_fraction) +
                            ": give a finite number >= 0 (0.05 is the default; 0 re-solves at every event)");
    } else if (app.count("--model-resolve-fraction") > 0) {
      throw radixk::Error("--model-resolve-fraction is the model engine's; with --engine smpi SimGrid re-solves at "
                          "every event (its time resolution is --cfg surf/precision:S)");
    }
    if (procs < 1) throw radixk::Error("--procs " + std::to_string(procs) + " must be at least 1");
    const radixk::platforms::Machine m = radixk::platforms::load_machine(machine_name);
    radixk::platforms::RunOptions ro;
    if (app.count("--ranks-per-node")) ro.ranks_per_node = ranks_per_node;
    if (!placement.empty()) {
      radixk::platforms::PlacementPolicy policy;
      std::string order;
      radixk::platforms::parse_placement(placement, policy, order);  // throws naming the choices
      ro.placement = policy;
      ro.mapping_order = order;
    }
    if (app.count("--placement-seed")) ro.seed = placement_seed;
    // Outputs first: a --json that cannot be written is refused now, not after the simulation.
    radixk::sim::check_output_file(json_out, "--json");
    if (!json_out.empty() && fs::path(json_out).extension() != ".jsonl" && fs::path(json_out).extension() != ".json")
      throw radixk::Error("--json '" + json_out + "': name it NAME.json (one JSON document) or NAME.jsonl (JSON Lines)");
    radixk::sim::check_input_file(calibration, "--calibration");
    check_target_k_table(m, app.remaining());
    RunFolderLock lock;
    if (run_dir.empty()) {
      run_dir = make_default_run_dir(m.name, procs);
    } else {
      std::error_code ec;
      fs::create_directories(run_dir, ec);
      if (ec || !fs::is_directory(run_dir))
        throw radixk::Error("--run-dir '" + run_dir + "': cannot create this folder (" +
                            (ec ? ec.message() : std::string("a file has that name")) + "); choose another");
    }
    run_dir = fs::absolute(run_dir).string();
    lock.take(run_dir);
    // A folder that held an earlier run: its result must not pass for this run's.
    if (fs::exists(run_dir + "/run.json") || fs::exists(run_dir + "/run.jsonl")) {
      std::printf("radixk-sim: --run-dir %s held an earlier run: its files are replaced\n", run_dir.c_str());
      fs::remove(run_dir + "/run.json");
      fs::remove(run_dir + "/run.jsonl");
    }
    // Platform, hostfile, options (errors: p larger than the machine, ranks per node beyond cores).
    radixk::platforms::RunFiles files = radixk::platforms::write_run_files(m, procs, run_dir, ro);
    // Compute costs for this machine's CPU.
    std::vector<std::string> args = app.remaining();
    // The run's results file has json_out's kind (.json: one document, .jsonl: JSON Lines).
    const bool lines = fs::path(json_out).extension() == ".jsonl";
    const std::string run_json = run_dir + (lines ? "/run.jsonl" : "/run.json");
    args.insert(args.end(), {"--format", format, "--payload", payload, "--json", run_json});
    // Which target-k table radixk-run uses: the machine's (by name) unless --ktable gives a file;
    // from a file with several tables (the paper's, say), the one named after the machine.
    std::string ktable_file;
    for (std::size_t i = 0; i + 1 < args.size(); ++i)
      if (args[i] == "--ktable") ktable_file = args[i + 1];
    const bool several = !ktable_file.empty() && radixk::load_ktables_json_file(ktable_file).size() > 1;
    if ((ktable_file.empty() || several) && !m.target_k_table.empty())
      args.insert(args.end(), {"--machine", m.target_k_table});
    json costs_doc;
    if (!no_costs) {
      const radixk::models::HostCalibration cal = calibration.empty() ? radixk::models::load_default_calibration()
                                                                       : radixk::models::read_calibration(calibration);
      // The node model: ranks on the fullest node share its memory (docs/cost_model.md).
      const int on_node = files.allocation.max_ranks_on_node();
      const radixk::ComputeCosts c =
          radixk::models::costs_for_machine(cal, radixk::models::parse_format(format), m, on_node);
      json caches = json::array();
      for (const auto& lvl : c.memory.cache)
        if (lvl.bytes > 0) caches.push_back({{"bytes", lvl.bytes}, {"bandwidth", lvl.bandwidth}});
      costs_doc = {{"per_blend", c.per_blend}, {"per_copy", c.per_copy},   {"per_step", c.per_step},
                   {"per_encode", c.per_encode}, {"per_byte", c.per_byte}, {"per_message", c.per_message},
                   {"memory", {{"blend_bytes", c.memory.blend_bytes}, {"copy_bytes", c.memory.copy_bytes},
                               {"encode_bytes", c.memory.encode_bytes}, {"serialize_bytes", c.memory.serialize_bytes},
                               {"caches", caches}, {"memory_bandwidth", c.memory.memory_bandwidth},
                               {"ranks_on_node", on_node}}},
                   {"machine", m.name},          {"format", format},
                   {"source", "host calibration " + (calibration.empty() ? radixk::models::default_calibration_path() : calibration) +
                                  ": cache-resident figures scaled by the machine's node.cpu clock and pixel_factor, "
                                  "memory part from node.memory and node.caches (docs/cost_model.md)"}};
      std::ofstream(run_dir + "/costs.json") << costs_doc.dump(1) << "\n";
      args.insert(args.end(), {"--costs", run_dir + "/costs.json"});
    }
    for (const auto& c : extra_cfg) {
      const auto colon = c.find(':');
      if (colon == std::string::npos || colon == 0 || colon + 1 == c.size() || c.rfind("--", 0) == 0)
        throw radixk::Error("--cfg '" + c + "': write KEY:VALUE without dashes, e.g. --cfg surf/precision:1e-9");
      files.cfg.push_back("--cfg=" + c);  // after the machine's: SimGrid keeps the last value
      std::ofstream(files.options_path, std::ios::app) << "--cfg=" << c << "\n";
    }
    if (!verbose) files.cfg.push_back("--log=root.thres:warning");  // SimGrid's configuration chatter stays in the log
    if (trace) {
      files.cfg.insert(files.cfg.end(), {"--cfg=tracing:yes", "--cfg=tracing/smpi:yes",
                                         "--cfg=tracing/filename:" + run_dir + "/trace.paje"});
      args.insert(args.end(), {"--phase-log", run_dir + "/phases.csv"});
    }
    const radixk::sim::ModelRun model_run{&m, &files.allocation, !no_limit_check, run_dir + "/engine-stats.json",
                                          resolve_fraction};
    std::uint64_t model_memory = 0;
    if (model) {
      // radixk-run's options as the model engine reads them, its refusals and its memory
      // estimate, before any work.
      try {
        model_memory = radixk::sim::validate_model_run(model_run, args);
      } catch (const radixk::Error& e) {
        std::fprintf(stderr, "radixk-sim: --engine model refused its options (nothing was simulated):\n  %s\n",
                     e.what());
        return 2;
      }
    }
    // Limits first: explain before SimGrid aborts.
    const radixk::sim::LimitReport lim = radixk::sim::check_limits(procs, payload == "modeled");
    if (!model && !no_limit_check && !lim.ok) {
      std::fprintf(stderr, "radixk-sim: this run would exceed a limit of this machine:%s\n(--no-limit-check to try anyway)\n",
                   lim.message.c_str());
      return 2;
    }
    // radixk-run's own option check, before the simulation.
    const std::string refused =
        model ? "" : validate_run_options(files, run_program_path(), args, procs, run_dir + "/validate.log");
    if (!refused.empty()) {
      std::fprintf(stderr, "radixk-sim: radixk-run refused its options (nothing was simulated):%s\n", refused.c_str());
      return 2;
    }
    std::vector<std::string> cmd;
    if (!model) {
      cmd = radixk::platforms::smpirun_command(files, run_program_path(), args);
      std::ofstream f(run_dir + "/command.sh");
      f << "#!/bin/sh\n# radixk-sim " << m.name << " p=" << procs << "\n";
      for (const auto& [k, v] : files.env) f << "export " << k << "=" << shell_quote(v) << "\n";
      for (const auto& a : cmd) f << shell_quote(a) << " ";
      f << "\n";
    }
    std::printf("radixk-sim  machine %s (%s)  p=%d  engine %s  run folder %s\n", m.name.c_str(),
                m.description.c_str(), procs, engine.c_str(), run_dir.c_str());
    if (!costs_doc.is_null())
      std::printf("  compute costs (s/px): blend %.3g  copy %.3g  encode %.3g  step %.3g s  message %.3g s\n",
                  costs_doc["per_blend"].get<double>(), costs_doc["per_copy"].get<double>(),
                  costs_doc["per_encode"].get<double>(), costs_doc["per_step"].get<double>(),
                  costs_doc["per_message"].get<double>());
    if (!costs_doc.is_null())
      std::printf("  memory: %.3g GB/s per rank (%d ranks on the fullest node), placement %s\n",
                  costs_doc["memory"]["memory_bandwidth"].get<double>() / 1e9,
                  costs_doc["memory"]["ranks_on_node"].get<int>(),
                  radixk::platforms::placement_name(files.allocation.placement, files.allocation.mapping_order).c_str());
    if (model)
      std::printf("  memory estimate (model engine): %.2f GiB, %.1f KiB per rank (an upper bound: sim/model_run.cpp)\n",
                  static_cast<double>(model_memory) / 1073741824.0,
                  static_cast<double>(model_memory) / 1024.0 / files.allocation.procs);
    std::fflush(stdout);
    if (dry_run) {
      if (model) std::printf("  dry run: options valid, nothing simulated\n");
      else std::printf("  dry run: %s/command.sh\n", run_dir.c_str());
      return 0;
    }
    if (model) {
      const int rc = radixk::sim::run_model(model_run, args);
      if (rc != 0) {
        std::fprintf(stderr, "radixk-sim: an invariant failed in the model engine (message above): this is a bug, "
                             "please report it\n");
        return 1;
      }
    } else if (const int rc = run_command(cmd, files.env, run_dir + "/smpirun.log"); rc != 0) {
      std::fprintf(stderr, "radixk-sim: smpirun exited with %d (log: %s/smpirun.log)%s\n", rc, run_dir.c_str(),
                   radixk::sim::explain_smpi_failure(rc, read_file(run_dir + "/smpirun.log")).c_str());
      return rc == 2 ? 2 : 1;
    }
    if (!json_out.empty()) {
      const std::string tmp = json_out + ".tmp";
      fs::copy_file(run_json, tmp, fs::copy_options::overwrite_existing);
      fs::rename(tmp, json_out);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "radixk-sim: error: %s\n", e.what());
    return 2;
  }
}
