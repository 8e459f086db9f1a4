// radixk::models network timing model: when does each message of a set of concurrent messages
// arrive, on a machine and allocation, as SMPI with the project's platform and options
// (network/model:CM02, crosstraffic off, docs/machines.md) would time it? Without SimGrid.
//
// What it reproduces (docs/netmodel.md):
//  - routes: the platform generator's own, through platforms::expected_route_keys (every link
//    of a route, its bandwidth, latency and sharing; a NIC that cannot bind is latency only). A
//    link is identified by its key (one per platform link name), so any link the platform puts
//    on a route (a node's memory link, say) is just another constraint here.
//  - one message = one flow: it starts when both sides are ready (SMPI's sends are rendezvous
//    with send-is-detached-thresh:0), spends the route latency without using bandwidth, then
//    moves size + 16 bytes (SMPI's envelope) at its max-min share; it arrives when the last byte
//    is through.
//  - shares: CM02's max-min (SimGrid 3.32 lmm::MaxMin): weighted progressive filling in which
//    a flow's weight is 1 / (its route latency), shared links carry the sum of their flows'
//    rates, fat pipes the largest, and a flow is bounded by the slowest link of its route and
//    by TCP-gamma / (2 x latency).
//  - events closer than the solver's time resolution (surf/precision) are handled together.
// What it does differently, for speed: shares are re-solved for the whole system only when the
// set of flows has changed by a fraction `resolve_fraction` of the flows active at the last
// solve (0 = at every event, as SimGrid). Between solves a flow that starts gets, per link,
// what the link has left or, if more, its weighted fair share among the flows now on it (the
// others are not slowed down until the next solve); a flow that ends frees its share for
// newcomers; the others keep their rates. Each solve costs O(active flows x hops x log links),
// so the total is O(messages x hops x log / resolve_fraction): no p^2 anything.
//
// Pure C++ (no SimGrid, no MPI), no global state.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "radixk/models/chunked_vector.hpp"
#include "radixk/models/flat_map.hpp"
#include "radixk/platforms/machine.hpp"

namespace radixk::models {

/// One link constraint of the max-min system.
struct NetLink {
  std::uint64_t key = 0;  ///< platforms::route_link_name(key) is its name in the platform
  double bandwidth = 0;  ///< B/s
  bool fatpipe = false;  ///< every flow may use the full bandwidth (nothing shared)
};

/// A message's route as the model uses it.
struct NetRoute {
  std::vector<std::uint32_t> links;  ///< constraints (links SimGrid's solver sees), in route order
  double latency = 0;                ///< s, every link of the route (also those left out of the solver)
  double bound = -1;                 ///< B/s, the slowest link of the route (-1: none)
};

/// The links of one machine and allocation, and the routes between ranks (from
/// platforms::expected_route_keys: torus, mesh and flat networks). Routes are computed once per
/// (source node, destination node) and numbered: every message between the same two nodes has
/// the same route, so the solver treats them as one class (netmodel.cpp, NetSim::solve). A
/// NetSim holds the route of each flow it was given until the flow is done; a route that was
/// held and is held no more is forgotten, and its number and link storage go to the next new
/// route (on a machine of one rank per node whose partners change every round, such as Intrepid,
/// every message has a node pair of its own, and keeping them all was 14% of a 32K run's memory).
class NetTopology {
public:
  /// A numbered route: its links are route_links()[link_begin, link_begin + link_count).
  struct RouteInfo {
    std::uint32_t link_begin = 0, link_count = 0;
    double latency = 0;  ///< s, every link of the route
    double bound = -1;   ///< B/s, the slowest solver link of the route (-1: none)
  };
  /// Throws platforms::MachineError for a topology whose routes are SimGrid's own (fat tree,
  /// dragonfly): use --engine smpi for those.
  NetTopology(const platforms::Machine& machine, const platforms::Allocation& alloc);
  const platforms::Machine& machine() const { return machine_; }
  const platforms::Allocation& allocation() const { return alloc_; }
  /// The route from rank a to rank b (links interned on first use).
  NetRoute route(int rank_a, int rank_b);
  /// The number of the route from rank a to rank b (computed on first use of its node pair).
  std::uint32_t route_id(int rank_a, int rank_b);
  /// One more holder of route `id` (a flow posted on it).
  void hold(std::uint32_t id) { ++route_holds_[id]; }
  /// One holder fewer; the route is forgotten when none is left (its number may then be reused).
  void let_go(std::uint32_t id);
  const RouteInfo& route_info(std::uint32_t id) const { return routes_[id]; }
  std::size_t route_count() const { return routes_.size(); }
  const std::vector<std::uint32_t>& route_links() const { return route_links_; }
  const std::vector<NetLink>& links() const { return links_; }

private:
  std::uint32_t intern(const platforms::RouteLinkKey& link);
  platforms::Machine machine_;
  platforms::Allocation alloc_;
  std::vector<NetLink> links_;
  struct KeyHash {
    std::size_t operator()(std::uint64_t x) const noexcept {  // splitmix64's finalizer
      x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
      x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
      return static_cast<std::size_t>(x ^ (x >> 31));
    }
  };
  FlatMap<std::uint64_t, std::uint32_t, KeyHash> ids_;  // link key -> link (looked up per link of every new route)
  std::vector<platforms::RouteLinkKey> route_scratch_;
  std::vector<RouteInfo> routes_;
  std::vector<std::uint64_t> route_pair_;   // per route: its key in route_of_pair_
  std::vector<std::uint32_t> route_holds_;  // per route: flows holding it
  std::vector<std::uint32_t> route_links_;
  FlatMap<std::uint64_t, std::uint32_t, KeyHash> route_of_pair_;  // (node a << 32 | node b) -> id
  std::vector<std::uint32_t> free_routes_;               // numbers of forgotten routes
  std::vector<std::vector<std::uint32_t>> free_links_;  // by link count: storage of forgotten routes
};

struct NetModelOptions {
  /// Re-solve the max-min shares when the number of flows started or ended since the last solve
  /// reaches this fraction of the flows active at that solve. 0: at every event (SimGrid's way).
  double resolve_fraction = 0.05;
  /// Also re-solve whenever flows start (a wave of new flows), whatever the fraction.
  bool solve_on_start = false;
  /// Also apply the fraction per connected component of the flow-link graph (components as of
  /// the last solve): a component whose own changes reach the fraction of its own flows is
  /// re-solved alone (with every flow now on its links), between global solves.
  bool component_resolve = false;
  /// Events within this many seconds of each other are handled together (SimGrid's
  /// surf/precision). Negative: the machine's platforms::solver_time_precision, as smpi_cfg sets.
  double time_precision = -1;
  /// Bytes added to every message (SMPI 3.32's envelope: payload = size + 16).
  double envelope_bytes = 16;
  /// CM02's TCP window bound: rate <= gamma / (2 x route latency) (smpi_cfg sets 1e12).
  double tcp_gamma = 1e12;
};

/// Counters of one simulation (for the speed/accuracy trade).
struct NetModelStats {
  std::size_t flows = 0;
  std::size_t solves = 0;
  std::size_t solved_flows = 0;         ///< sum over solves of the active flows solved
  std::size_t solved_flow_entries = 0;  ///< sum over solves of (route classes x hops): the solver's work
  std::size_t event_batches = 0;
  std::size_t stalled_starts = 0;  ///< flows that started between solves with nothing left on a link
  std::size_t local_solves = 0;    ///< of them, solves of one component (component_resolve)
};

/// One message for the batch interface.
struct NetMessage {
  int src = 0, dst = 0;  ///< ranks
  double bytes = 0;      ///< payload (the envelope is added)
  double post = 0;       ///< when the sender posts it (s)
  double ready = 0;      ///< when the receiver has posted its receive (s)
};

/// Event-driven flow simulation: post flows, step to their completions, post more. The caller
/// (a round engine) reacts to completions, e.g. a rank starts its next round.
class NetSim {
public:
  explicit NetSim(NetTopology& topology, NetModelOptions options = {});
  ~NetSim();  // lets go of the routes of the flows not done
  NetSim(const NetSim&) = delete;
  NetSim& operator=(const NetSim&) = delete;

  /// A flow from rank src to rank dst of `bytes` payload, starting at `start` (>= now()).
  /// Returns its id (0, 1, 2, ... in posting order).
  std::size_t post(int src, int dst, double bytes, double start);
  struct Completion {
    std::size_t flow;
    double time;
  };
  /// Advances to the next moment at which flows complete; appends them to `done` (cleared
  /// first). Returns false when no flow is left in flight.
  bool step(std::vector<Completion>& done);
  double now() const { return now_; }
  const NetModelStats& stats() const { return stats_; }

private:
  enum class State : std::uint8_t { Waiting, Active, Done };
  /// What the solver needs of a route (the same for every flow on it).
  struct RouteClass {
    double weight = 1;  ///< 1 / penalty (CM02: penalty = route latency)
    double bound = -1;
    std::uint32_t link_begin = 0;  ///< in topology.route_links()
    std::uint16_t link_count = 0;
    bool bound_matters = false;
  };
  /// A posted flow. While it is active, its state lives in the active set's slot active_index.
  /// Its State is kept apart (flow_state_), so that a chunk of flows that are all done can be
  /// freed (release_done_chunks) while stale completion events still name them.
  struct Flow {
    RouteClass rc;  ///< its route's (computed when posted: a NetSim may see few of many routes)
    double bytes = 0;  ///< payload + envelope
    std::uint32_t route = 0;  ///< NetTopology route id
    std::uint32_t active_index = 0;
  };
  struct Event {
    double time;
    std::uint32_t flow;
    std::uint32_t version;
    bool operator>(const Event& o) const { return time > o.time || (time == o.time && flow > o.flow); }
  };
  RouteClass route_class(std::uint32_t route) const;
  const std::uint32_t* links_of(const RouteClass& rc) const { return topo_.route_links().data() + rc.link_begin; }
  /// Solves the active slots `slots[0, n)` (all of them, 0 .. n-1, when slots is null).
  void solve(const std::uint32_t* slots, std::size_t n, bool full);
  void note_change(std::uint32_t flow, std::uint32_t comp);
  void solve_components();
  void provisional(std::uint32_t slot);
  void schedule_end(std::uint32_t slot);
  void advance(std::uint32_t slot);
  void activate(std::uint32_t flow);
  void deactivate(std::uint32_t slot);
  void push_end(const Event& e);
  void push_start(const Event& e);
  Event pop_end();
  Event pop_start();

  NetTopology& topo_;
  NetModelOptions opt_;
  double eps_ = 0;
  double now_ = 0;
  // Every posted flow, by id (chunks: no copy as it grows). A chunk whose flows are all done is
  // freed at the next step (nothing reads a done flow's record: 40 B a message, 120 MB of
  // intrepid 32,768 64 MP's 3 million); flow_state_ (1 B a flow) stays for every flow.
  ChunkedVector<Flow> flows_;
  std::vector<State> flow_state_;
  std::vector<std::uint32_t> chunk_done_;      // per chunk of flows_: how many of its flows are done
  std::vector<std::uint32_t> chunks_to_free_;  // chunks that filled with done flows this step
  void mark_done(std::uint32_t flow);
  void release_done_chunks();
  // The active flows, one slot each, dense and in activation order but for the swap of a
  // flow that ends with the last one (the order a solve numbers route classes in): a solve
  // streams through these arrays instead of visiting flows scattered in flows_.
  std::vector<std::uint32_t> active_;  // slot -> flow
  std::vector<RouteClass> act_rc_;
  std::vector<std::uint32_t> act_route_, act_ver_;
  std::vector<double> act_rem_, act_rate_, act_upd_;  // remaining bytes, B/s, time act_rem_ refers to
  std::vector<Event> starts_, ends_;  // min-heaps
  std::vector<double> residual_;      // per link: bandwidth left since the last solve
  std::size_t changes_ = 0, active_at_solve_ = 0;
  bool stalled_ = false;
  NetModelStats stats_;
  // Solver scratch (kept to avoid reallocating): active flows and their links renumbered.
  struct LinkState {
    double remaining = 0, usage = 0;
    std::uint32_t unfixed = 0, off = 0, fill = 0;
    bool folded = false;  ///< a fat pipe, or crossed by one class: a bound of its classes, not in the heap
  };
  // The solve works on route classes (active flows with the same route: same links, weight and
  // bound, so the same max-min rate): sf_* are per class, sf_count_ its flows, sf_route_ its
  // route and sf_rc_ its route data (copied from its first flow, so that the class pass reads
  // no flow).
  std::vector<double> sf_weight_, sf_bound_, sf_rate_, sf_count_;
  std::vector<char> sf_fixed_;
  std::vector<RouteClass> sf_rc_;
  std::vector<std::uint32_t> sf_off_, sf_links_, sl_global_, sl_flows_, local_of_, class_of_route_, sf_route_,
      flow_class_;
  std::vector<LinkState> sl_;
  struct LevelKey {  // a link's entry (its only one) in the solve's order of levels
    double level;
    std::uint32_t link;
    bool operator>(const LevelKey& o) const { return level > o.level || (level == o.level && link > o.link); }
  };
  std::vector<LevelKey> order_, raised_;  // the solve's links by first level (sorted), and those re-keyed (a heap)
  std::vector<LevelKey> order_tmp_;       // the sort's scratch
  std::vector<std::pair<double, std::uint32_t>> bounded_;  // bounded classes by the level their bound is reached
  std::vector<std::pair<double, std::uint32_t>> bounded_tmp_;
  std::vector<double> wsum_;  // per link: sum of the weights of its active flows
  // component_resolve: active flows per link, components of the last solves, BFS marks.
  std::vector<std::vector<std::uint32_t>> link_flows_;
  std::vector<std::uint32_t> flow_pos_begin_;  // per flow: its entries in flow_pos_
  std::vector<std::uint32_t> flow_pos_, comp_, comp_size_, comp_changes_, comp_queue_, mark_flow_, mark_link_;
  std::vector<std::vector<std::uint32_t>> comp_seeds_;
  std::vector<char> comp_queued_;
  std::uint32_t mark_ = 0;
};

/// Batch interface: arrival time of each message (message i starts at max(post, ready)).
std::vector<double> arrival_times(NetTopology& topology, const std::vector<NetMessage>& messages,
                                  const NetModelOptions& options = {}, NetModelStats* stats = nullptr);

}  // namespace radixk::models
