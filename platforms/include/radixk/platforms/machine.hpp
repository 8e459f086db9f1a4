// radixk::platforms — machine descriptions, rank placement and SMPI run files.
//
// A machine is a JSON file (schema in docs/machines.md) in which every hardware figure carries
// its unit and its source. This header loads and validates one, places p ranks on its nodes
// and writes what smpirun needs (platform, hostfile, --cfg options). It does not depend on
// SimGrid: the SimGrid platform itself is built by radixk_platform_loader (simgrid_builder.hpp).
//
// Nothing here keeps mutable global state: SMPI folds all ranks into one process.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace radixk::platforms {

/// Every error in this library: names the bad value and says what to do.
class MachineError : public std::invalid_argument {
public:
  using std::invalid_argument::invalid_argument;
};

/// How a figure was obtained. "specified": a hardware document states it; "measured": a
/// published measurement; "inferred": derived from cited figures (the derivation is in the
/// source text); "assumed": no source, a stated assumption.
enum class Basis { Specified, Measured, Inferred, Assumed };

/// One hardware figure: {"value": 425, "unit": "MB/s", "source": "...", "basis": "specified"}.
struct Figure {
  double value = 0;     ///< as written in the file
  std::string unit;     ///< as written in the file
  double si = 0;        ///< in SI base units: B/s, s, Hz, flop/cycle, or a plain count
  std::string source;   ///< where it comes from (never empty)
  Basis basis = Basis::Specified;
};

enum class TopologyKind { Torus, Flat, FatTree, Dragonfly };
enum class Sharing { SplitDuplex, Shared, FatPipe };
enum class PlacementPolicy { Block, Scattered };

/// A torus partition the machine allocates for a given node count (Blue Gene style).
struct Partition {
  std::size_t nodes = 0;
  std::vector<unsigned> dims;
  bool wrap = true;  ///< false: a mesh (no wrap-around links)
};

struct Topology {
  TopologyKind kind = TopologyKind::Flat;
  std::string source;
  // Torus: either fixed dims (the whole machine, jobs placed inside it) or partitions.
  std::vector<unsigned> dims;
  bool wrap = true;
  std::vector<Partition> partitions;  ///< sorted by node count; empty when dims is fixed
  // Fat tree (SimGrid's PGFT parameters, leaves = product of down).
  unsigned levels = 0;
  std::vector<unsigned> down, up, link_count;
  // Dragonfly: (count, links) for groups, chassis per group, routers per chassis.
  std::pair<unsigned, unsigned> groups{0, 0}, chassis{0, 0}, routers{0, 0};
  unsigned nodes_per_router = 0;
};

struct LinkSpec {
  Figure bandwidth;  ///< per direction
  Figure latency;
  Sharing sharing = Sharing::SplitDuplex;
};

struct NicSpec {
  Figure bandwidth;  ///< injection (and ejection) bandwidth per direction, per NIC
  Figure latency;    ///< charged once on the way out and once on the way in
  Figure cores_per_nic;
  Sharing sharing = Sharing::SplitDuplex;
};

struct CpuSpec {
  std::string model;
  Figure clock;            ///< Hz
  Figure flops_per_cycle;  ///< double precision, per core
  /// Per-pixel throughput per clock cycle relative to the reference core of docs/machines.md.
  Figure pixel_factor;
};

struct Machine {
  std::string name;
  std::string description;
  std::string file;  ///< the file it was read from
  Figure nodes;      ///< node count of the whole machine
  Figure cores_per_node;
  Figure ranks_per_node;
  CpuSpec cpu;
  LinkSpec intranode;  ///< rank-to-rank on one node (memory copy), the loopback of a host
  Topology topology;
  LinkSpec link;            ///< network links (torus, fat tree, dragonfly)
  Figure router_latency;    ///< per hop, added to every network link's latency
  std::optional<LinkSpec> switch_spec;  ///< flat: the switch crossing (latency; bandwidth per port)
  NicSpec nic;
  PlacementPolicy placement = PlacementPolicy::Block;
  std::uint64_t seed = 0;
  double lb_threshold = 0;  ///< the load-balance threshold L
  std::string target_k_table;
  std::string json;  ///< the validated document, for writing the resolved run file

  /// Speed of one core in flop/s (clock x flops per cycle): the SimGrid host speed.
  double core_speed() const { return cpu.clock.si * cpu.flops_per_cycle.si; }
  /// Node positions in the network (torus: product of the largest partition or dims).
  std::size_t positions() const;
};

/// Built-in machine names (files platforms/machines/<name>.json in the search folders).
std::vector<std::string> builtin_machines();
/// Folders searched for built-in names: the source tree, then the install prefix.
std::vector<std::string> machine_search_dirs();

/// Loads and validates a machine: a built-in name ("intrepid") or a path to a JSON file.
/// Throws MachineError naming the file, the JSON path and the expected form.
Machine load_machine(const std::string& name_or_path);
/// Parses and validates a JSON text; `file` is only used in messages.
Machine parse_machine(const std::string& json_text, const std::string& file);

/// Overrides of the machine's defaults for one run.
struct RunOptions {
  std::optional<int> ranks_per_node;
  std::optional<PlacementPolicy> placement;
  std::optional<std::uint64_t> seed;
};

/// Where p ranks go. Nodes are identified by their network position (torus: x + X*(y + Y*z)).
struct Allocation {
  int procs = 0;
  int ranks_per_node = 1;
  PlacementPolicy placement = PlacementPolicy::Block;
  std::uint64_t seed = 0;
  TopologyKind kind = TopologyKind::Flat;
  std::vector<unsigned> dims;  ///< torus: the partition (or whole machine) shape
  bool wrap = true;
  std::size_t positions = 0;            ///< node positions in the network built for this run
  std::vector<std::size_t> nodes;       ///< nodes used, in rank order (node of rank r is nodes[r / rpn])
  std::size_t node_of_rank(int rank) const;
  std::vector<unsigned> coords(std::size_t node) const;  ///< torus coordinates of a node
};

/// Places p ranks. Block: consecutive positions from 0. Scattered: a seeded uniform sample of
/// positions (as a shared machine hands out free nodes), ranks per node kept consecutive.
/// Throws MachineError if p needs more nodes than the machine has, or ranks per node > cores.
Allocation allocate(const Machine& machine, int procs, const RunOptions& options = {});

/// SimGrid host name of a node position.
std::string host_name(std::size_t node);

/// One link of a route as the generated platform names it.
struct RouteLink {
  std::string name;
  double bandwidth = 0;  ///< B/s
  double latency = 0;    ///< s
  Sharing sharing = Sharing::Shared;  ///< FatPipe: flows do not share it (each gets the bandwidth)
  /// False for a NIC that can never be a bottleneck (nic_can_bind): its latency is charged
  /// but the generated platform leaves the link out of the route, so SimGrid's solver never
  /// sees it.
  bool in_solver = true;
};
/// Whether a node's NIC can limit its traffic in this allocation. In a direct network (torus,
/// mesh) every byte a node injects leaves on one of its outgoing network links (at most 2 per
/// dimension longer than 1) and every byte it receives arrives on one of as many incoming
/// links; if the NIC carries at least that much (split duplex: per direction; shared: both
/// directions together; fat pipe: one link's bandwidth per flow), it can never be the
/// bottleneck and max-min rates are the same without it. Intrepid: 6 x 425 MB/s = the DMA
/// engine's 2.55 GB/s. Flat networks: always true (the NIC is the node's only link).
bool nic_can_bind(const Machine& machine, const Allocation& alloc);
/// The route the generated platform gives a message from node a to node b (torus, mesh and
/// flat topologies; fat tree and dragonfly routes are SimGrid's own and not predicted here).
std::vector<RouteLink> expected_route(const Machine& machine, const Allocation& alloc, std::size_t node_a,
                                      std::size_t node_b);
/// Network hops (router-to-router links) between two nodes: torus/mesh distance, 0 for flat.
std::size_t network_hops(const Allocation& alloc, std::size_t node_a, std::size_t node_b);

/// Time resolution of SimGrid's solver for this machine (surf/precision): its smallest nonzero
/// link latency (intranode, network link + hop, NIC, switch), at most 1 us and at least 1 ns.
double solver_time_precision(const Machine& machine);
/// The --cfg options smpirun needs for this machine (scale options and the network model).
std::vector<std::string> smpi_cfg(const Machine& machine);

/// What write_run_files produced.
struct RunFiles {
  std::string dir;
  std::string platform_path;  ///< the platform library to pass to smpirun -platform
  std::string machine_file;   ///< the resolved machine (p, shape and nodes fixed) the library reads
  std::string hostfile_path;  ///< one line per rank
  std::string options_path;   ///< smpi.options: one --cfg per line
  std::vector<std::string> cfg;
  std::vector<std::pair<std::string, std::string>> env;  ///< RADIXK_MACHINE_FILE=machine_file
  Allocation allocation;
};
/// Environment variable through which the platform library finds the resolved machine.
inline constexpr const char* kMachineFileEnv = "RADIXK_MACHINE_FILE";

/// Writes machine.resolved.json, hostfile and smpi.options into dir (created if needed).
RunFiles write_run_files(const Machine& machine, int procs, const std::string& dir,
                         const RunOptions& options = {});
/// The full smpirun command line for a program (the caller sets RunFiles::env).
std::vector<std::string> smpirun_command(const RunFiles& files, const std::string& program,
                                         const std::vector<std::string>& program_args = {});
/// Path of the platform library (build tree if present, else install prefix).
std::string platform_library_path();

/// A run file read back: the machine and its allocation, as the platform library sees them.
struct ResolvedRun {
  Machine machine;
  Allocation allocation;
};
ResolvedRun load_run(const std::string& machine_file);

std::string to_string(TopologyKind kind);
std::string to_string(PlacementPolicy policy);

}  // namespace radixk::platforms
