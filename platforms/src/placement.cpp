// Rank placement (block or seeded scatter) and the routes the generated platform gives.
#include "radixk/platforms/machine.hpp"

#include <algorithm>

#include "json_reader.hpp"

#include <numeric>
#include <unordered_map>
#include <random>

namespace radixk::platforms {
namespace {

/// Uniform integer in [0, bound) from raw mt19937_64 output by rejection, so the sequence is
/// the same on every standard library (std::uniform_int_distribution is not specified).
std::uint64_t bounded(std::mt19937_64& rng, std::uint64_t bound) {
  const std::uint64_t limit = UINT64_MAX - UINT64_MAX % bound;
  std::uint64_t x;
  do x = rng();
  while (x >= limit);
  return x % bound;
}

std::string network_zone_name() { return "network"; }

std::string torus_link(std::size_t from, std::size_t to, bool up) {
  return network_zone_name() + "_link_from_" + std::to_string(from) + "_to_" + std::to_string(to) +
         (up ? "_UP" : "_DOWN");
}

}  // namespace

std::string host_name(std::size_t node) { return "node-" + std::to_string(node); }

std::size_t Allocation::node_of_rank(int rank) const {
  if (rank < 0 || rank >= procs)
    throw MachineError("rank " + std::to_string(rank) + " out of range [0, " + std::to_string(procs) + ")");
  return rank_nodes[static_cast<std::size_t>(rank)];
}

int Allocation::max_ranks_on_node() const {
  if (most_on_node > 0) return most_on_node;
  std::unordered_map<std::size_t, int> count;
  int most = 0;
  for (const std::size_t n : rank_nodes) most = std::max(most, ++count[n]);
  return most;
}

std::vector<unsigned> Allocation::coords(std::size_t node) const {
  std::vector<unsigned> c(dims.size());
  for (std::size_t j = 0; j < dims.size(); ++j) {
    c[j] = static_cast<unsigned>(node % dims[j]);
    node /= dims[j];
  }
  return c;
}

namespace {
Allocation place(const Machine& m, int procs, const RunOptions& options);
}

Allocation allocate(const Machine& m, int procs, const RunOptions& options) {
  Allocation a = place(m, procs, options);
  a.most_on_node = 0;
  a.most_on_node = a.max_ranks_on_node();  // counted once: routes ask for it per message
  return a;
}

namespace {
Allocation place(const Machine& m, int procs, const RunOptions& options) {
  Allocation a;
  if (procs < 1)
    throw MachineError("procs = " + std::to_string(procs) + ": the number of ranks must be at least 1");
  a.procs = procs;
  a.ranks_per_node = options.ranks_per_node.value_or(static_cast<int>(m.ranks_per_node.si));
  const int cores = static_cast<int>(m.cores_per_node.si);
  if (a.ranks_per_node < 1 || a.ranks_per_node > cores)
    throw MachineError("machine " + m.name + ": ranks per node = " + std::to_string(a.ranks_per_node) +
                       " but a node has " + std::to_string(cores) + " cores; use 1 to " + std::to_string(cores) +
                       " ranks per node");
  a.placement = options.placement.value_or(m.placement);
  a.mapping_order = options.placement ? options.mapping_order.value_or("") : m.mapping_order;
  if (a.placement == PlacementPolicy::Mapping) {
    PlacementPolicy check;
    std::string order;
    parse_placement(a.mapping_order, check, order);  // throws for a bad order
    if (m.topology.kind != TopologyKind::Torus)
      throw MachineError("machine " + m.name + ": placement " + a.mapping_order + " is a Blue Gene/P mapping order, " +
                         "which needs a 3-dimensional torus (X, Y, Z); this machine's network is " +
                         to_string(m.topology.kind) + ": use block, cyclic or scattered");
  }
  a.seed = options.seed.value_or(m.seed);
  a.kind = m.topology.kind;
  const std::size_t need = (static_cast<std::size_t>(procs) + a.ranks_per_node - 1) / a.ranks_per_node;
  const auto machine_nodes = static_cast<std::size_t>(m.nodes.si);
  auto too_big = [&](std::size_t have, const std::string& what) {
    throw MachineError("machine " + m.name + ": p = " + std::to_string(procs) + " ranks at " +
                       std::to_string(a.ranks_per_node) + " per node need " + std::to_string(need) +
                       " nodes, but " + what + " has " + std::to_string(have) + " (at most " +
                       std::to_string(have * a.ranks_per_node) + " ranks); use fewer ranks" +
                       (a.ranks_per_node < cores ? " or more ranks per node (up to " + std::to_string(cores) + ")"
                                                 : ""));
  };
  if (need > machine_nodes) too_big(machine_nodes, "the machine");

  if (m.topology.kind == TopologyKind::Torus) {
    if (m.topology.partitions.empty()) {
      a.dims = m.topology.dims;
      a.wrap = m.topology.wrap;
    } else {
      const Partition* chosen = nullptr;
      for (const auto& part : m.topology.partitions)
        if (part.nodes >= need) {
          chosen = &part;
          break;
        }
      if (!chosen) too_big(m.topology.partitions.back().nodes, "its largest partition");
      a.dims = chosen->dims;
      a.wrap = chosen->wrap;
    }
    a.positions = std::accumulate(a.dims.begin(), a.dims.end(), std::size_t{1},
                                  [](std::size_t x, unsigned d) { return x * d; });
  } else {
    a.positions = m.positions();
  }
  if (need > a.positions) too_big(a.positions, "the network");

  a.rank_nodes.resize(static_cast<std::size_t>(procs));
  if (a.placement == PlacementPolicy::Mapping) {
    if (a.dims.size() != 3)
      throw MachineError("machine " + m.name + ": placement " + a.mapping_order + " needs a 3-dimensional torus, " +
                         "this one has " + std::to_string(a.dims.size()) + " dimensions: use block, cyclic or scattered");
    // Mixed radix over the letters, the first fastest: X, Y, Z the partition's extents, T the
    // ranks per node. Rank r's digit for a letter is its coordinate along it.
    const std::size_t extent[4] = {a.dims[0], a.dims[1], a.dims[2], static_cast<std::size_t>(a.ranks_per_node)};
    for (int r = 0; r < procs; ++r) {
      std::size_t rest = static_cast<std::size_t>(r), c[4] = {0, 0, 0, 0};
      for (const char letter : a.mapping_order) {
        const int d = letter == 'X' ? 0 : letter == 'Y' ? 1 : letter == 'Z' ? 2 : 3;
        c[d] = rest % extent[d];
        rest /= extent[d];
      }
      a.rank_nodes[static_cast<std::size_t>(r)] = c[0] + a.dims[0] * (c[1] + a.dims[1] * c[2]);
    }
    std::vector<char> seen(a.positions, 0);
    for (const std::size_t n : a.rank_nodes)
      if (!seen[n]) {
        seen[n] = 1;
        a.nodes.push_back(n);
      }
    return a;
  }
  a.nodes.resize(need);
  if (a.placement == PlacementPolicy::Block || a.placement == PlacementPolicy::Cyclic) {
    std::iota(a.nodes.begin(), a.nodes.end(), std::size_t{0});
  } else {
    // Partial Fisher-Yates over all positions: a seeded uniform sample without replacement.
    std::vector<std::size_t> pool(a.positions);
    std::iota(pool.begin(), pool.end(), std::size_t{0});
    std::mt19937_64 rng(a.seed);
    for (std::size_t i = 0; i < need; ++i) {
      const std::size_t j = i + bounded(rng, pool.size() - i);
      std::swap(pool[i], pool[j]);
      a.nodes[i] = pool[i];
    }
  }
  for (int r = 0; r < procs; ++r)
    a.rank_nodes[static_cast<std::size_t>(r)] =
        a.nodes[a.placement == PlacementPolicy::Cyclic ? static_cast<std::size_t>(r) % need
                                                       : static_cast<std::size_t>(r / a.ranks_per_node)];
  return a;
}
}  // namespace

std::size_t network_hops(const Allocation& a, std::size_t node_a, std::size_t node_b) {
  if (a.kind != TopologyKind::Torus) return 0;
  const auto ca = a.coords(node_a), cb = a.coords(node_b);
  std::size_t hops = 0;
  for (std::size_t j = 0; j < a.dims.size(); ++j) {
    const unsigned d = a.dims[j];
    const unsigned fwd = (cb[j] + d - ca[j]) % d;
    hops += a.wrap ? std::min(fwd, d - fwd) : (cb[j] > ca[j] ? cb[j] - ca[j] : ca[j] - cb[j]);
  }
  return hops;
}

bool nic_can_bind(const Machine& m, const Allocation& a) {
  if (a.kind != TopologyKind::Torus) return true;
  std::size_t directions = 0;  // outgoing network links of a node, at most
  for (unsigned d : a.dims) directions += d > 1 ? 2 : 0;
  const double nic = m.nic.bandwidth.si * (m.cores_per_node.si / m.nic.cores_per_nic.si);
  const double links = static_cast<double>(directions) * m.link.bandwidth.si;
  const double slack = 1e-9 * std::max(nic, links);  // 6 x 425e6 and 2.55e9 are equal, not less
  switch (m.nic.sharing) {
    case Sharing::SplitDuplex: return nic + slack < links;
    case Sharing::Shared: return nic + slack < 2 * links;
    case Sharing::FatPipe: return nic + slack < m.link.bandwidth.si;
  }
  return true;
}

double onnode_memory_bandwidth(const Machine& m) {
  return m.memory.sustained_all_cores.si / (2 * m.onnode_mpi.copies.si);
}

bool memory_can_bind(const Machine& m, const Allocation& a) {
  if (a.max_ranks_on_node() > 1) return true;
  const double nic = m.nic.bandwidth.si * (m.cores_per_node.si / m.nic.cores_per_nic.si);
  double out = nic;  // what the node can inject per direction
  if (a.kind == TopologyKind::Torus) {
    std::size_t directions = 0;
    for (unsigned d : a.dims) directions += d > 1 ? 2 : 0;
    out = std::min(nic, static_cast<double>(directions) * m.link.bandwidth.si);
  } else if (a.kind != TopologyKind::Flat) {
    return true;  // what-if networks: always modelled
  }
  const double in_and_out = m.nic.sharing == Sharing::SplitDuplex ? 2 * out : out;
  return in_and_out >= m.memory.sustained_all_cores.si;
}

namespace {
// Route link keys: the link's kind in the top 8 bits, then its node (node links) or its two
// ends (torus links, 28 bits each).
enum class LinkKind : std::uint64_t { Loopback = 1, Shm, Memory, Nic, NicUp, NicDown, Switch, TorusUp, TorusDown, Torus };
constexpr int kKindShift = 56, kEndBits = 28;
constexpr std::uint64_t kEndMask = (std::uint64_t{1} << kEndBits) - 1;
std::uint64_t node_key(LinkKind kind, std::size_t node) {
  return (static_cast<std::uint64_t>(kind) << kKindShift) | static_cast<std::uint64_t>(node);
}
std::uint64_t torus_key(LinkKind kind, std::size_t from, std::size_t to) {
  return (static_cast<std::uint64_t>(kind) << kKindShift) | (static_cast<std::uint64_t>(from) << kEndBits) |
         static_cast<std::uint64_t>(to);
}
}  // namespace

std::string route_link_name(std::uint64_t key) {
  const auto kind = static_cast<LinkKind>(key >> kKindShift);
  const std::uint64_t low = key & ((std::uint64_t{1} << kKindShift) - 1);
  const std::size_t from = static_cast<std::size_t>(low >> kEndBits), to = static_cast<std::size_t>(low & kEndMask);
  switch (kind) {
    case LinkKind::Loopback: return "loopback-" + host_name(low);
    case LinkKind::Shm: return "shm-" + host_name(low);
    case LinkKind::Memory: return "memory-" + host_name(low);
    case LinkKind::Nic: return "nic-" + host_name(low);
    case LinkKind::NicUp: return "nic-" + host_name(low) + "_UP";
    case LinkKind::NicDown: return "nic-" + host_name(low) + "_DOWN";
    case LinkKind::Switch: return "switch";
    case LinkKind::TorusUp: return torus_link(from, to, true);
    case LinkKind::TorusDown: return torus_link(from, to, false);
    case LinkKind::Torus: {
      const std::string name = torus_link(from, to, true);
      return name.substr(0, name.rfind('_'));
    }
  }
  throw MachineError("route_link_name: " + std::to_string(key) + " is not a route link key");
}

void expected_route_keys(const Machine& m, const Allocation& a, std::size_t node_a, std::size_t node_b,
                         std::vector<RouteLinkKey>& route) {
  if (std::max(node_a, node_b) > kEndMask)
    throw MachineError("expected_route: node " + std::to_string(std::max(node_a, node_b)) + " beyond the " +
                       std::to_string(kEndMask + 1) + " node positions routes can name");
  const double nics = m.cores_per_node.si / m.nic.cores_per_nic.si;
  const bool memory = memory_can_bind(m, a);
  auto memory_link = [&](std::size_t node) {
    return RouteLinkKey{node_key(LinkKind::Memory, node), m.memory.sustained_all_cores.si, 0.0, Sharing::Shared};
  };
  if (node_a == node_b) {
    route.push_back({node_key(LinkKind::Loopback, node_a), m.intranode.bandwidth.si, m.intranode.latency.si,
                     m.intranode.sharing});
    if (memory) {
      route.push_back({node_key(LinkKind::Shm, node_a), onnode_memory_bandwidth(m), 0.0, Sharing::Shared});
      route.push_back(memory_link(node_a));
    }
    return;
  }
  const bool split = m.nic.sharing == Sharing::SplitDuplex;
  const double nic_bw = m.nic.bandwidth.si * nics, nic_lat = m.nic.latency.si;
  const Sharing nic_sharing = split ? Sharing::Shared : m.nic.sharing;  // one direction of a split link is shared
  const bool nic_in_solver = nic_can_bind(m, a);
  // The NIC before the source's memory, as the platform builder orders them (a workaround for
  // SimGrid 3.32's lazy re-solve, simgrid_builder.cpp; the order changes nothing else).
  route.push_back({node_key(split ? LinkKind::NicUp : LinkKind::Nic, node_a), nic_bw, nic_lat, nic_sharing,
                   nic_in_solver});
  if (memory) route.push_back(memory_link(node_a));
  switch (a.kind) {
    case TopologyKind::Flat:
      route.push_back({node_key(LinkKind::Switch, 0),
                       m.switch_spec->sharing == Sharing::FatPipe ? nic_bw : m.switch_spec->bandwidth.si,
                       m.switch_spec->latency.si, m.switch_spec->sharing});
      break;
    case TopologyKind::Torus: {
      // Dimension-ordered: dimension 0 first. Direction rule of SimGrid 3.32's TorusZone
      // (fixed per dimension from the source and target coordinates; the tie at exactly
      // d/2 goes up from the lower half and down from the upper half). A mesh never wraps.
      const double bw = m.link.bandwidth.si, lat = m.link.latency.si + m.router_latency.si;
      const bool split_links = m.link.sharing == Sharing::SplitDuplex;
      const Sharing sharing = split_links ? Sharing::Shared : m.link.sharing;
      std::size_t cur = node_a, stride = 1, ra = node_a, rb = node_b;
      for (std::size_t j = 0; j < a.dims.size(); stride *= a.dims[j], ++j) {
        const unsigned d = a.dims[j], s = static_cast<unsigned>(ra % d), t = static_cast<unsigned>(rb % d);
        ra /= d;
        rb /= d;
        if (s == t) continue;
        const bool up = a.wrap ? ((t > s && t <= s + d / 2) || (s > d / 2 && (s + d / 2) % d >= t)) : t > s;
        unsigned c = s;
        while (c != t) {
          const unsigned next = up ? (c + 1) % d : (c + d - 1) % d;
          const std::size_t next_node = cur - std::size_t{c} * stride + std::size_t{next} * stride;
          // The link "from x to x+1" is named after its lower end; traversed up or down.
          const std::size_t from = up ? cur : next_node, to = up ? next_node : cur;
          const LinkKind kind = !split_links ? LinkKind::Torus : up ? LinkKind::TorusUp : LinkKind::TorusDown;
          route.push_back({torus_key(kind, from, to), bw, lat, sharing});
          cur = next_node;
          c = next;
        }
      }
      break;
    }
    default:
      throw MachineError("expected_route: topology " + to_string(a.kind) +
                         " routes are SimGrid's own; ask the platform (Host::route_to) instead");
  }
  route.push_back({node_key(split ? LinkKind::NicDown : LinkKind::Nic, node_b), nic_bw, nic_lat, nic_sharing,
                   nic_in_solver});
  if (memory) route.push_back(memory_link(node_b));
}

std::vector<RouteLink> expected_route(const Machine& m, const Allocation& a, std::size_t node_a,
                                      std::size_t node_b) {
  std::vector<RouteLinkKey> keys;
  expected_route_keys(m, a, node_a, node_b, keys);
  std::vector<RouteLink> route;
  route.reserve(keys.size());
  for (const auto& k : keys) route.push_back({route_link_name(k.key), k.bandwidth, k.latency, k.sharing, k.in_solver});
  return route;
}

}  // namespace radixk::platforms
