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
/// Rank placement (docs/machines.md, "Placement"). Block: a node filled before the next.
/// Cyclic: round robin over the job's nodes (rank r on node r mod n). Scattered: a seeded
/// sample of free nodes, each filled before the next. Mapping: a Blue Gene/P mapping order
/// (a permutation of the letters X, Y, Z, T, fastest-varying first; T is the core within the
/// node), as mpirun -mapping on BG/P takes it.
enum class PlacementPolicy { Block, Cyclic, Scattered, Mapping };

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

/// A node's memory system (radixk-machine/2). Bandwidths count bytes read plus bytes written.
struct MemorySpec {
  Figure peak;                 ///< B/s, the memory type's arithmetic peak for the whole node
  Figure sustained_one_core;   ///< B/s, what one core streams (STREAM-like) with the node otherwise idle
  Figure sustained_all_cores;  ///< B/s, what all cores stream together (the node's sustained total)
  Figure numa_domains;         ///< memory controllers (sockets) with their own memory
};

/// One cache level. A rank's share is size / (ranks sharing it): see rank_cache_share().
struct CacheSpec {
  unsigned level = 0;
  Figure size;           ///< bytes
  Figure cores_sharing;  ///< cores that share one instance (a divisor of the node's cores)
  Figure bandwidth;      ///< B/s one core moves to and from it (read + write)
};

/// MPI between two ranks of one node (the shared-memory path of that era's MPI).
struct OnNodeMpiSpec {
  Figure latency;              ///< one small message, end to end
  Figure pair_bandwidth;       ///< B/s one pair reaches alone (a per-message cap)
  Figure aggregate_bandwidth;  ///< B/s all pairs of a node together (recorded; the memory link models it)
  Figure copies;               ///< memory copies per message byte (each reads and writes the byte)
};

/// Per-message MPI software overhead, LogGP style (o: CPU time to post one message; g: gap
/// between messages). Absent figures were not measured; the cost model then uses the host
/// calibration scaled to the CPU.
struct MpiOverheadSpec {
  std::optional<Figure> o;
  std::optional<Figure> g;
};

struct Machine {
  std::string name;
  std::string description;
  std::string file;  ///< the file it was read from
  Figure nodes;      ///< node count of the whole machine
  Figure cores_per_node;
  Figure ranks_per_node;
  CpuSpec cpu;
  LinkSpec intranode;  ///< rank-to-rank on one node: latency and pair bandwidth of onnode_mpi
  MemorySpec memory;
  std::vector<CacheSpec> caches;  ///< by increasing level
  OnNodeMpiSpec onnode_mpi;
  MpiOverheadSpec mpi_overhead;
  Topology topology;
  LinkSpec link;            ///< network links (torus, fat tree, dragonfly)
  Figure router_latency;    ///< per hop, added to every network link's latency
  std::optional<LinkSpec> switch_spec;  ///< flat: the switch crossing (latency; bandwidth per port)
  NicSpec nic;
  PlacementPolicy placement = PlacementPolicy::Block;
  std::string mapping_order;  ///< Mapping: e.g. "XYZT"
  std::string placement_source;
  std::uint64_t seed = 0;
  double lb_threshold = 0;  ///< the load-balance threshold L
  std::string target_k_table;
  std::string json;  ///< the validated document, for writing the resolved run file

  /// Speed of one core in flop/s (clock x flops per cycle): the SimGrid host speed.
  double core_speed() const { return cpu.clock.si * cpu.flops_per_cycle.si; }
  /// Node positions in the network (torus: product of the largest partition or dims).
  std::size_t positions() const;
};

/// Bytes of cache `c` one rank may count on when `ranks_on_node` ranks share the node's cores
/// evenly: size / min(cores_sharing, ranks per cache instance), at least one rank.
double rank_cache_share(const Machine& machine, const CacheSpec& c, int ranks_on_node);
/// Memory bandwidth one rank gets when `ranks_on_node` ranks stream at once:
/// min(sustained_one_core, sustained_all_cores / ranks_on_node).
double rank_memory_bandwidth(const Machine& machine, int ranks_on_node);

/// The schema this library reads.
inline constexpr const char* kMachineSchema = "radixk-machine/2";
/// Upgrades a radixk-machine/1 document (JSON text) to radixk-machine/2: the node memory,
/// caches, on-node MPI and placement source are filled with stated assumptions (each figure
/// "basis": "assumed", its source saying what it was derived from). Returns the new text;
/// `assumed` receives one line per figure added. Throws MachineError for anything but a /1
/// document. radixk-platform --upgrade FILE --out NEW runs it.
std::string upgrade_machine_v1(const std::string& json_text, const std::string& file,
                               std::vector<std::string>& assumed);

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
  std::optional<std::string> mapping_order;  ///< with placement Mapping
  std::optional<std::uint64_t> seed;
};

/// Where p ranks go. Nodes are identified by their network position (torus: x + X*(y + Y*z)).
struct Allocation {
  int procs = 0;
  int ranks_per_node = 1;
  PlacementPolicy placement = PlacementPolicy::Block;
  std::string mapping_order;  ///< Mapping only
  std::uint64_t seed = 0;
  TopologyKind kind = TopologyKind::Flat;
  std::vector<unsigned> dims;  ///< torus: the partition (or whole machine) shape
  bool wrap = true;
  std::size_t positions = 0;            ///< node positions in the network built for this run
  std::vector<std::size_t> nodes;       ///< nodes used, in order of their lowest rank
  std::vector<std::size_t> rank_nodes;  ///< node position of every rank
  std::size_t node_of_rank(int rank) const;
  /// Ranks on the fullest node (what the cost model charges for memory sharing).
  int max_ranks_on_node() const;
  int most_on_node = 0;  ///< max_ranks_on_node() as allocate() counted it (0: count on each call)
  std::vector<unsigned> coords(std::size_t node) const;  ///< torus coordinates of a node
};

/// Places p ranks (PlacementPolicy). Throws MachineError if p needs more nodes than the machine
/// has, ranks per node > cores, or the topology cannot hold the placement (a mapping order on a
/// network without X, Y, Z coordinates).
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
/// The capacity of a node's shared-memory link `shm-node-N`, which only on-node messages cross:
/// sustained_all_cores / (2 x copies) (each copy reads and writes every byte). They also cross
/// the node's memory link once, as NIC transfers do at each end (docs/machines.md).
double onnode_memory_bandwidth(const Machine& machine);
/// Whether the node memory link can limit a flow, so the platform puts it in routes. True when
/// some node holds more than one rank (on-node messages cross it). With one
/// rank per node only NIC traffic crosses it (once at each end); if everything the node's
/// network can carry in and out together stays below the sustained all-core bandwidth, it
/// never binds and is left out (as a NIC that cannot bind): Intrepid in SMP mode.
bool memory_can_bind(const Machine& machine, const Allocation& alloc);
/// The route the generated platform gives a message from node a to node b (torus, mesh and
/// flat topologies; fat tree and dragonfly routes are SimGrid's own and not predicted here).
std::vector<RouteLink> expected_route(const Machine& machine, const Allocation& alloc, std::size_t node_a,
                                      std::size_t node_b);

/// A link of a route without its name: `key` identifies the link within the allocation (two
/// links have the same key exactly when the platform gives them the same name; see
/// route_link_name). For callers that compute millions of routes (the model engine).
struct RouteLinkKey {
  std::uint64_t key = 0;
  double bandwidth = 0;  ///< B/s
  double latency = 0;    ///< s
  Sharing sharing = Sharing::Shared;
  bool in_solver = true;  ///< as RouteLink::in_solver
};
/// expected_route(machine, alloc, node_a, node_b) with keys instead of names, appended to `out`
/// (not cleared). Same links, same order, same figures.
void expected_route_keys(const Machine& machine, const Allocation& alloc, std::size_t node_a, std::size_t node_b,
                         std::vector<RouteLinkKey>& out);
/// The platform's name of the link with this key (what expected_route calls it).
std::string route_link_name(std::uint64_t key);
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
/// "block", "cyclic", "scattered", or a mapping order ("TXYZ", "XYZT", ...: any permutation of
/// X, Y, Z, T). Throws MachineError naming the text and the choices.
void parse_placement(const std::string& text, PlacementPolicy& policy, std::string& mapping_order);
/// The placement as parse_placement reads it ("block", ..., or the mapping order).
std::string placement_name(PlacementPolicy policy, const std::string& mapping_order);

}  // namespace radixk::platforms
