// Network timing model (see netmodel.hpp and docs/netmodel.md).
#include "radixk/models/netmodel.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>
#include <stdexcept>

namespace radixk::models {

namespace rp = radixk::platforms;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

// Sorts keys that are in increasing order of their second field (a link, a class) into
// increasing (level, second) order, level(key) being a double >= 0 (or -0.0): the order std::sort
// with that comparison gives, by a stable LSD radix sort of the levels' bits (a non-negative
// double's bits order as it does; -0.0 counts as 0), 11 bits a pass, skipping the passes in
// which every key has the same digit (most of the exponent's). `tmp` is scratch. A solve sorts
// 10-30 thousand links: std::sort of them was 14% of a jaguar 32K run (docs/netmodel.md,
// "Constant factors, the sort of levels").
template <class Key, class Level>
void sort_by_level(std::vector<Key>& keys, std::vector<Key>& tmp, Level level) {
  const std::size_t n = keys.size();
  auto bits = [&](const Key& k) {
    const double d = level(k);
    std::uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    return (u >> 63) ? std::uint64_t{0} : u;
  };
  if (n < 64) {
    std::stable_sort(keys.begin(), keys.end(), [&](const Key& a, const Key& b) { return level(a) < level(b); });
    return;
  }
  constexpr int kBits = 11, kPasses = 6;
  constexpr std::uint32_t kMask = (1u << kBits) - 1;
  std::array<std::array<std::uint32_t, 1u << kBits>, kPasses> count{};
  for (const Key& k : keys) {
    const std::uint64_t u = bits(k);
    for (int p = 0; p < kPasses; ++p) ++count[p][(u >> (p * kBits)) & kMask];
  }
  tmp.resize(n);
  Key* src = keys.data();
  Key* dst = tmp.data();
  for (int p = 0; p < kPasses; ++p) {
    auto& c = count[p];
    if (c[(bits(src[0]) >> (p * kBits)) & kMask] == n) continue;  // one digit: order unchanged
    std::uint32_t sum = 0;
    for (auto& x : c) {
      const std::uint32_t t = x;
      x = sum;
      sum += t;
    }
    for (std::size_t i = 0; i < n; ++i) dst[c[(bits(src[i]) >> (p * kBits)) & kMask]++] = src[i];
    std::swap(src, dst);
  }
  if (src != keys.data()) keys.swap(tmp);
}
}  // namespace

// ---- topology ---------------------------------------------------------------------------------

NetTopology::NetTopology(const rp::Machine& machine, const rp::Allocation& alloc) : machine_(machine), alloc_(alloc) {
  if (alloc.kind != rp::TopologyKind::Torus && alloc.kind != rp::TopologyKind::Flat)
    throw rp::MachineError("network model: machine " + machine.name + " has a " + rp::to_string(alloc.kind) +
                           " network, whose routes are SimGrid's own; the model covers torus, mesh and flat "
                           "networks (use --engine smpi for this machine)");
}

std::uint32_t NetTopology::intern(const rp::RouteLinkKey& link) {
  auto [id, added] = ids_.try_emplace(link.key, static_cast<std::uint32_t>(links_.size()));
  if (added) links_.push_back({link.key, link.bandwidth, link.sharing == rp::Sharing::FatPipe});
  return *id;
}

std::uint32_t NetTopology::route_id(int rank_a, int rank_b) {
  const int na = alloc_.node_of_rank(rank_a), nb = alloc_.node_of_rank(rank_b);
  const std::uint64_t key = (static_cast<std::uint64_t>(static_cast<std::uint32_t>(na)) << 32) |
                            static_cast<std::uint32_t>(nb);
  if (const std::uint32_t* known = route_of_pair_.find(key)) return *known;
  std::uint32_t id;
  if (!free_routes_.empty()) {
    id = free_routes_.back();
    free_routes_.pop_back();
  } else {
    if (routes_.size() >= std::numeric_limits<std::uint32_t>::max())
      throw std::length_error("network model: too many routes (at most 2^32 - 1)");
    id = static_cast<std::uint32_t>(routes_.size());
    routes_.emplace_back();
    route_pair_.push_back(0);
    route_holds_.push_back(0);
  }
  route_of_pair_.try_emplace(key, id);
  route_pair_[id] = key;  // (its holds are 0: a new number, or one let go by all)
  RouteInfo r;
  route_scratch_.clear();
  rp::expected_route_keys(machine_, alloc_, na, nb, route_scratch_);
  std::uint32_t n = 0;
  for (std::size_t i = 0; i < route_scratch_.size(); ++i) {
    const rp::RouteLinkKey l = route_scratch_[i];
    r.latency += l.latency;
    if (!l.in_solver) continue;  // a NIC that cannot bind: latency only, as in the platform
    if (r.bound < 0 || l.bandwidth < r.bound) r.bound = l.bandwidth;
    route_scratch_[n++] = l;  // the solver's links, in route order, at the front
  }
  // Its links go where a forgotten route of as many links had its own, else at the end.
  if (n < free_links_.size() && !free_links_[n].empty()) {
    r.link_begin = free_links_[n].back();
    free_links_[n].pop_back();
  } else {
    r.link_begin = static_cast<std::uint32_t>(route_links_.size());
    route_links_.resize(route_links_.size() + n);
  }
  r.link_count = n;
  for (std::uint32_t i = 0; i < n; ++i) route_links_[r.link_begin + i] = intern(route_scratch_[i]);
  routes_[id] = r;
  return id;
}

void NetTopology::let_go(std::uint32_t id) {
  if (route_holds_[id] == 0) throw std::logic_error("network model: a route let go more often than held");
  if (--route_holds_[id] > 0) return;
  if (std::uint32_t* v = route_of_pair_.find(route_pair_[id])) route_of_pair_.erase(v);
  const RouteInfo& r = routes_[id];
  if (free_links_.size() <= r.link_count) free_links_.resize(r.link_count + 1);
  free_links_[r.link_count].push_back(r.link_begin);
  free_routes_.push_back(id);
}

NetRoute NetTopology::route(int rank_a, int rank_b) {
  const RouteInfo& info = routes_[route_id(rank_a, rank_b)];
  NetRoute r;
  r.links.assign(route_links_.begin() + info.link_begin, route_links_.begin() + info.link_begin + info.link_count);
  r.latency = info.latency;
  r.bound = info.bound;
  return r;
}

// ---- simulation -------------------------------------------------------------------------------

NetSim::NetSim(NetTopology& topology, NetModelOptions options) : topo_(topology), opt_(options) {
  eps_ = opt_.time_precision >= 0 ? opt_.time_precision : rp::solver_time_precision(topo_.machine());
  if (!(opt_.resolve_fraction >= 0) || !std::isfinite(opt_.resolve_fraction))
    throw std::invalid_argument("network model: resolve_fraction must be a finite number >= 0 (0: solve at every event)");
}

NetSim::~NetSim() {
  for (std::size_t i = 0; i < flows_.size(); ++i)
    if (flow_state_[i] != State::Done) topo_.let_go(flows_[i].route);  // its chunk is held
}

void NetSim::mark_done(std::uint32_t f) {
  flow_state_[f] = State::Done;
  const std::size_t c = f / ChunkedVector<Flow>::kChunk;
  if (++chunk_done_[c] == ChunkedVector<Flow>::kChunk) chunks_to_free_.push_back(static_cast<std::uint32_t>(c));
}

void NetSim::release_done_chunks() {
  for (const std::uint32_t c : chunks_to_free_) flows_.release_chunk(c);
  chunks_to_free_.clear();
}

void NetSim::push_end(const Event& e) {
  ends_.push_back(e);
  std::push_heap(ends_.begin(), ends_.end(), std::greater<>());
}
void NetSim::push_start(const Event& e) {
  starts_.push_back(e);
  std::push_heap(starts_.begin(), starts_.end(), std::greater<>());
}
NetSim::Event NetSim::pop_end() {
  std::pop_heap(ends_.begin(), ends_.end(), std::greater<>());
  const Event e = ends_.back();
  ends_.pop_back();
  return e;
}
NetSim::Event NetSim::pop_start() {
  std::pop_heap(starts_.begin(), starts_.end(), std::greater<>());
  const Event e = starts_.back();
  starts_.pop_back();
  return e;
}

std::size_t NetSim::post(int src, int dst, double bytes, double start) {
  if (!(bytes >= 0) || !std::isfinite(bytes))
    throw std::invalid_argument("network model: message size must be a finite number of bytes >= 0, got " +
                                std::to_string(bytes));
  if (!std::isfinite(start) || start < now_ - eps_)
    throw std::invalid_argument("network model: a message cannot start at " + std::to_string(start) +
                                " s, before the simulation's current time " + std::to_string(now_) + " s");
  if (flows_.size() >= std::numeric_limits<std::uint32_t>::max())
    throw std::length_error("network model: too many messages (at most 2^32 - 1)");
  const std::uint32_t route = topo_.route_id(src, dst);
  topo_.hold(route);  // until the flow is done (step) or this NetSim goes (its destructor)
  const RouteClass rc = route_class(route);
  const auto& links = topo_.links();
  for (std::size_t l = residual_.size(); l < links.size(); ++l) residual_.push_back(links[l].bandwidth);
  wsum_.resize(links.size(), 0.0);
  Flow f;
  f.route = route;
  f.rc = rc;
  f.bytes = bytes + opt_.envelope_bytes;
  const double activate = std::max(start, now_) + topo_.route_info(route).latency;
  const auto id = static_cast<std::uint32_t>(flows_.size());
  if (opt_.component_resolve) {
    flow_pos_begin_.push_back(static_cast<std::uint32_t>(flow_pos_.size()));
    flow_pos_.resize(flow_pos_.size() + rc.link_count, 0);
    comp_.push_back(kNone);
    if (link_flows_.size() < links.size()) link_flows_.resize(links.size());
  }
  flows_.push_back(f);
  flow_state_.push_back(State::Waiting);
  if (chunk_done_.size() * ChunkedVector<Flow>::kChunk < flows_.size()) chunk_done_.push_back(0);
  push_start({activate, id, 0});
  ++stats_.flows;
  return id;
}

NetSim::RouteClass NetSim::route_class(std::uint32_t route) const {
  RouteClass rc;
  const NetTopology::RouteInfo& r = topo_.route_info(route);
  const auto& links = topo_.links();
  if (r.link_count > std::numeric_limits<std::uint16_t>::max())
    throw std::length_error("network model: a route of " + std::to_string(r.link_count) + " links (at most 65,535)");
  rc.link_begin = r.link_begin;
  rc.link_count = static_cast<std::uint16_t>(r.link_count);
  // CM02: the sharing penalty is the route latency (weight-S = 0); a flow without latency keeps
  // SimGrid's initial penalty of 1.
  rc.weight = r.latency > 0 ? 1.0 / r.latency : 1.0;
  rc.bound = r.bound;
  if (r.latency > 0 && opt_.tcp_gamma > 0) {
    const double gamma = opt_.tcp_gamma / (2 * r.latency);
    rc.bound = rc.bound < 0 ? gamma : std::min(rc.bound, gamma);
  }
  // The bound can only bind below every shared link of the route (a shared link alone gives a
  // flow at most its bandwidth already); otherwise the solve need not track it.
  double shared_min = kInf;
  const std::uint32_t* rl = topo_.route_links().data() + r.link_begin;
  for (std::uint32_t i = 0; i < r.link_count; ++i)
    if (!links[rl[i]].fatpipe) shared_min = std::min(shared_min, links[rl[i]].bandwidth);
  rc.bound_matters = rc.bound > 0 && rc.bound < shared_min;
  return rc;
}

void NetSim::advance(std::uint32_t a) {
  if (act_rate_[a] > 0) act_rem_[a] -= act_rate_[a] * (now_ - act_upd_[a]);
  act_upd_[a] = now_;
}

void NetSim::schedule_end(std::uint32_t a) {
  if (act_rate_[a] > 0) push_end({now_ + std::max(act_rem_[a], 0.0) / act_rate_[a], active_[a], act_ver_[a]});
}

void NetSim::activate(std::uint32_t f) {
  Flow& fl = flows_[f];
  flow_state_[f] = State::Active;
  fl.active_index = static_cast<std::uint32_t>(active_.size());
  active_.push_back(f);
  act_rc_.push_back(fl.rc);
  act_route_.push_back(fl.route);
  act_ver_.push_back(0);
  act_rem_.push_back(fl.bytes);
  act_rate_.push_back(0);
  act_upd_.push_back(now_);
}

void NetSim::deactivate(std::uint32_t a) {
  const std::uint32_t last = static_cast<std::uint32_t>(active_.size() - 1);
  if (a != last) {
    active_[a] = active_[last];
    flows_[active_[a]].active_index = a;
    act_rc_[a] = act_rc_[last];
    act_route_[a] = act_route_[last];
    act_ver_[a] = act_ver_[last];
    act_rem_[a] = act_rem_[last];
    act_rate_[a] = act_rate_[last];
    act_upd_[a] = act_upd_[last];
  }
  active_.pop_back();
  act_rc_.pop_back();
  act_route_.pop_back();
  act_ver_.pop_back();
  act_rem_.pop_back();
  act_rate_.pop_back();
  act_upd_.pop_back();
}

void NetSim::provisional(std::uint32_t a) {
  const auto& links = topo_.links();
  const RouteClass& rc = act_rc_[a];
  const std::uint32_t* rl = links_of(rc);
  double rate = rc.bound > 0 ? rc.bound : kInf;
  for (std::uint32_t i = 0; i < rc.link_count; ++i) {
    const std::uint32_t l = rl[i];
    // What the link has left, or if more its weighted fair share among the flows on it now
    // (bandwidth x weight / sum of their weights); its other flows keep their rates until
    // the next solve, so a link may carry up to that share more than its bandwidth meanwhile.
    const double share = std::max(residual_[l], links[l].bandwidth * rc.weight / std::max(wsum_[l], rc.weight));
    rate = std::min(rate, links[l].fatpipe ? links[l].bandwidth : share);
  }
  if (!(rate > 1e-9 * (rc.bound > 0 ? rc.bound : 1.0))) {
    act_rate_[a] = 0;  // nothing left on a link: waits for the next solve
    stalled_ = true;
    ++stats_.stalled_starts;
    return;
  }
  act_rate_[a] = rate;
  for (std::uint32_t i = 0; i < rc.link_count; ++i) {
    const std::uint32_t l = rl[i];
    if (!links[l].fatpipe) residual_[l] = std::max(residual_[l] - rate, 0.0);
  }
  schedule_end(a);
}

// Weighted progressive filling, as SimGrid 3.32's lmm::MaxMin::maxmin_solve: with a level
// lambda rising, flow i gets lambda * weight_i; a shared link saturates when the sum of its
// flows' rates reaches its bandwidth (lambda = remaining / sum of unfixed weights), a fat pipe
// when its largest flow does (lambda = bandwidth / largest unfixed weight); a flow whose bound
// is reached first (lambda = bound / weight) is fixed at its bound. Fixed flows free nothing.
// The active flows and their links are renumbered 0..n-1 so that the solve's arrays are dense.
void NetSim::solve(const std::uint32_t* slots, std::size_t n, bool full) {
  ++stats_.solves;
  if (!full) ++stats_.local_solves;
  const auto& links = topo_.links();
  const std::size_t nl = links.size();
  if (local_of_.size() < nl) local_of_.resize(nl, kNone);
  for (std::size_t l = residual_.size(); l < nl; ++l) residual_.push_back(links[l].bandwidth);

  // Route classes: the active flows grouped by route, in order of first appearance (a class's
  // flows share links, weight and bound, so progressive filling gives them one rate: the solve
  // fixes a class at once, its weight counted once per flow on shared links). Their links get
  // local numbers so that the solve's arrays are dense.
  if (class_of_route_.size() < topo_.route_count()) class_of_route_.resize(topo_.route_count(), kNone);
  flow_class_.resize(n);
  sf_route_.clear();
  sf_count_.clear();
  sf_rc_.clear();
  constexpr std::size_t kAhead = 8;  // classes' links lie anywhere in route_links(): fetch a few ahead
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t a = slots ? slots[i] : static_cast<std::uint32_t>(i);
    advance(a);
    std::uint32_t& c = class_of_route_[act_route_[a]];
    if (c == kNone) {  // a new class: what the class pass needs of its route, read here once
      c = static_cast<std::uint32_t>(sf_route_.size());
      sf_route_.push_back(act_route_[a]);
      sf_count_.push_back(0);
      sf_rc_.push_back(act_rc_[a]);
    }
    sf_count_[c] += 1;
    flow_class_[i] = c;
  }
  const std::size_t nc = sf_route_.size();
  sf_weight_.resize(nc);
  sf_bound_.resize(nc);
  sf_rate_.assign(nc, 0.0);
  sf_fixed_.assign(nc, 0);
  sf_off_.resize(nc + 1);
  sf_links_.clear();
  sl_global_.clear();
  const std::uint32_t* all_links = topo_.route_links().data();
  for (std::size_t c = 0; c < nc; ++c) {
    if (c + kAhead < nc) __builtin_prefetch(all_links + sf_rc_[c + kAhead].link_begin);
    const RouteClass& rc = sf_rc_[c];
    class_of_route_[sf_route_[c]] = kNone;
    sf_weight_[c] = rc.weight;
    sf_bound_[c] = rc.bound_matters ? rc.bound : -1;
    sf_off_[c] = static_cast<std::uint32_t>(sf_links_.size());
    for (std::uint32_t j = 0; j < rc.link_count; ++j) {
      const std::uint32_t g = all_links[rc.link_begin + j];
      std::uint32_t& loc = local_of_[g];
      if (loc == kNone) {
        loc = static_cast<std::uint32_t>(sl_global_.size());
        sl_global_.push_back(g);
      }
      sf_links_.push_back(loc);
    }
  }
  sf_off_[nc] = static_cast<std::uint32_t>(sf_links_.size());
  stats_.solved_flows += n;
  stats_.solved_flow_entries += sf_links_.size();
  const std::size_t m = sl_global_.size();
  // Links: state and their classes (CSR by link).
  sl_.assign(m, LinkState{});
  for (const std::uint32_t l : sf_links_) ++sl_[l].unfixed;
  std::uint32_t pos = 0;
  for (auto& L : sl_) {
    L.off = L.fill = pos;
    pos += L.unfixed;
  }
  sl_flows_.resize(pos);
  for (std::uint32_t i = 0; i < nc; ++i)
    for (std::uint32_t j = sf_off_[i]; j < sf_off_[i + 1]; ++j) sl_flows_[sl_[sf_links_[j]].fill++] = i;
  std::vector<LevelKey>& order = order_;
  order.clear();
  auto key_of = [&](const LinkState& L) { return std::max(L.remaining, 0.0) / L.usage; };
  for (std::uint32_t l = 0; l < m; ++l) {
    LinkState& L = sl_[l];
    const NetLink& link = links[sl_global_[l]];
    L.remaining = link.bandwidth;
    auto* b = sl_flows_.data() + L.off;
    auto* e = sl_flows_.data() + L.fill;
    if (link.fatpipe || e - b == 1) {
      // A constraint that only bounds each class on it alone is folded into their bounds and
      // kept out of the order of levels: a fat pipe (every flow may use its bandwidth: a class's
      // flows reach it at level bandwidth / weight) and a shared link that one class crosses
      // (its flows saturate it together at bandwidth / their number). About half of a jaguar
      // solve's links are of this kind, and a heap popped them with nothing left to fix. The
      // link still records what its classes take, for the residual below.
      L.folded = true;
      for (auto* q = b; q != e; ++q) {
        // The rate its saturation gives (level x weight, level = bandwidth / the class's usage of
        // it), computed as the heap did, so that the rates are the same to the last bit.
        const double w = sf_weight_[*q];
        const double cap = (link.bandwidth / (link.fatpipe ? w : w * sf_count_[*q])) * w;
        sf_bound_[*q] = sf_bound_[*q] < 0 ? cap : std::min(sf_bound_[*q], cap);
      }
      continue;
    }
    for (auto* q = b; q != e; ++q) L.usage += sf_weight_[*q] * sf_count_[*q];
    if (L.usage > 0) order.push_back({key_of(L), l});
  }
  // The links in order of their first level: most are passed over with nothing left to fix
  // (their classes were fixed on another link), which costs nothing in a sorted list and a
  // pop in a heap. A link whose level has risen when it is reached moves to a heap of re-keyed
  // links (`raised`); the next link is the smaller of the two heads, (level, link) ordered, so
  // the order is the one a single heap of all links gives.
  sort_by_level(order, order_tmp_, [](const LevelKey& k) { return k.level; });
  std::vector<LevelKey>& raised = raised_;
  raised.clear();
  std::size_t next_sorted = 0;
  // Bounded flows in the order their bound is reached.
  auto& bounded = bounded_;
  bounded.clear();
  for (std::uint32_t i = 0; i < nc; ++i)
    if (sf_bound_[i] > 0) bounded.emplace_back(sf_bound_[i] / sf_weight_[i], i);
  sort_by_level(bounded, bounded_tmp_, [](const std::pair<double, std::uint32_t>& b) { return b.first; });
  std::size_t next_bound = 0;
  auto unfixed_bound = [&] {  // the next bounded class not fixed yet (bounded.size(): none)
    while (next_bound < bounded.size() && sf_fixed_[bounded[next_bound].second]) ++next_bound;
    return next_bound;
  };

  auto fix = [&](std::uint32_t i, double rate) {
    sf_rate_[i] = rate;
    sf_fixed_[i] = 1;
    const double w = sf_weight_[i] * sf_count_[i], total = rate * sf_count_[i];
    for (std::uint32_t j = sf_off_[i]; j < sf_off_[i + 1]; ++j) {
      LinkState& L = sl_[sf_links_[j]];
      --L.unfixed;
      L.remaining -= total;  // (a fat pipe's is not used)
      if (L.folded) continue;  // it bounds its classes alone: no level to keep
      L.usage -= w;
      if (L.unfixed > 0 && L.usage <= 1e-9 * w) {  // rounding: recount exactly
        L.usage = 0;
        for (std::uint32_t q = L.off; q < L.fill; ++q)
          if (!sf_fixed_[sl_flows_[q]]) L.usage += sf_weight_[sl_flows_[q]] * sf_count_[sl_flows_[q]];
      }
      // A link's level (remaining / usage) only rises as flows are fixed below it, so its entry
      // (in the order or in the heap of raised links) stays a lower bound and is re-keyed when
      // it is reached.
    }
  };

  auto dead = [&](const LevelKey& k) {  // nothing left to fix on it
    const LinkState& L = sl_[k.link];
    return L.unfixed == 0 || !(L.usage > 0);
  };
  for (;;) {
    while (next_sorted < order.size() && dead(order[next_sorted])) ++next_sorted;
    while (!raised.empty() && dead(raised.front())) {
      std::pop_heap(raised.begin(), raised.end(), std::greater<>());
      raised.pop_back();
    }
    const bool from_sorted =
        next_sorted < order.size() && (raised.empty() || raised.front() > order[next_sorted]);
    if (!from_sorted && raised.empty()) {  // what is left is bounded by folded links alone
      if (unfixed_bound() == bounded.size()) break;
      const std::uint32_t i = bounded[next_bound++].second;
      fix(i, sf_bound_[i]);
      continue;
    }
    const LevelKey top = from_sorted ? order[next_sorted] : raised.front();
    LinkState& L = sl_[top.link];
    const double level = key_of(L);
    if (level > top.level * (1 + 1e-12)) {
      if (from_sorted) {  // it leaves the sorted list for the heap of raised links
        ++next_sorted;
        raised.push_back({level, top.link});
        std::push_heap(raised.begin(), raised.end(), std::greater<>());
        continue;
      }
      // Re-key in place: the top's new level sifts down (one pass instead of a pop and a push;
      // the valid entries and their order are the same).
      const std::size_t hn = raised.size();
      std::size_t at = 0;
      const LevelKey moving{level, top.link};
      for (;;) {
        std::size_t child = 2 * at + 1;
        if (child >= hn) break;
        if (child + 1 < hn && raised[child] > raised[child + 1]) ++child;
        if (!(moving > raised[child])) break;
        raised[at] = raised[child];
        at = child;
      }
      raised[at] = moving;
      continue;
    }
    if (unfixed_bound() < bounded.size() && bounded[next_bound].first < level) {
      const std::uint32_t i = bounded[next_bound++].second;
      fix(i, sf_bound_[i]);
      continue;
    }
    if (from_sorted) {
      ++next_sorted;
    } else {
      std::pop_heap(raised.begin(), raised.end(), std::greater<>());
      raised.pop_back();
    }
    for (std::uint32_t q = L.off; q < L.fill; ++q) {
      const std::uint32_t i = sl_flows_[q];
      if (!sf_fixed_[i]) fix(i, level * sf_weight_[i]);
    }
  }
  // Rates back to the flows; what each link has left for flows that start before the next
  // solve (a link no active flow crosses got every share back as its flows ended: it is at
  // its bandwidth already); completion events.
  for (std::uint32_t l = 0; l < m; ++l) {
    const std::uint32_t g = sl_global_[l];
    residual_[g] = links[g].fatpipe ? links[g].bandwidth : std::max(sl_[l].remaining, 0.0);
    local_of_[g] = kNone;
  }
  if (full) ends_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t a = slots ? slots[i] : static_cast<std::uint32_t>(i);
    const double rate = act_rate_[a] = sf_rate_[flow_class_[i]];
    const std::uint32_t version = ++act_ver_[a];
    if (rate > 0) ends_.push_back({now_ + std::max(act_rem_[a], 0.0) / rate, active_[a], version});
    if (!full && rate > 0) std::push_heap(ends_.begin(), ends_.end(), std::greater<>());
  }
  if (full) std::make_heap(ends_.begin(), ends_.end(), std::greater<>());
  if (opt_.component_resolve) {
    // Components of the solved flows (union-find over their links), numbered afresh.
    if (full) {
      comp_size_.clear();
      comp_changes_.clear();
      comp_seeds_.clear();
      comp_queued_.clear();
      comp_queue_.clear();
    }
    std::vector<std::uint32_t> parent(m);
    for (std::uint32_t l = 0; l < m; ++l) parent[l] = l;
    auto find = [&](std::uint32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    for (std::uint32_t c = 0; c < nc; ++c)
      for (std::uint32_t j = sf_off_[c] + 1; j < sf_off_[c + 1]; ++j) {
        const std::uint32_t a = find(sf_links_[sf_off_[c]]), b = find(sf_links_[j]);
        if (a != b) parent[a] = b;
      }
    std::vector<std::uint32_t> id_of(m, kNone);
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t r = find(sf_links_[sf_off_[flow_class_[i]]]);
      if (id_of[r] == kNone) {
        id_of[r] = static_cast<std::uint32_t>(comp_size_.size());
        comp_size_.push_back(0);
        comp_changes_.push_back(0);
        comp_seeds_.emplace_back();
        comp_queued_.push_back(0);
      }
      comp_[active_[slots ? slots[i] : i]] = id_of[r];
      ++comp_size_[id_of[r]];
    }
  }
  if (full) {
    changes_ = 0;
    active_at_solve_ = active_.size();
    stalled_ = false;
  }
}

void NetSim::note_change(std::uint32_t f, std::uint32_t c) {
  if (c == kNone || c >= comp_size_.size()) return;
  ++comp_changes_[c];
  const RouteClass& rc = flows_[f].rc;
  for (std::uint32_t i = 0; i < rc.link_count; ++i) comp_seeds_[c].push_back(links_of(rc)[i]);
  if (!comp_queued_[c] &&
      static_cast<double>(comp_changes_[c]) >= opt_.resolve_fraction * static_cast<double>(comp_size_[c])) {
    comp_queued_[c] = 1;
    comp_queue_.push_back(c);
  }
}

// Re-solves each queued component alone: every active flow reachable from the links its changes
// touched (so every flow on every link of the set is in it, and capacities are whole).
void NetSim::solve_components() {
  const auto& links = topo_.links();
  if (mark_link_.size() < links.size()) mark_link_.resize(links.size(), 0);
  if (mark_flow_.size() < flows_.size()) mark_flow_.resize(flows_.size(), 0);
  std::vector<std::uint32_t> set, frontier;
  for (const std::uint32_t c : comp_queue_) {
    ++mark_;
    set.clear();
    frontier.clear();
    for (const std::uint32_t l : comp_seeds_[c])
      if (mark_link_[l] != mark_) {
        mark_link_[l] = mark_;
        frontier.push_back(l);
      }
    const std::size_t limit = 4 * static_cast<std::size_t>(comp_size_[c]) + 64;
    bool too_big = false;
    while (!frontier.empty() && !too_big) {
      const std::uint32_t l = frontier.back();
      frontier.pop_back();
      for (const std::uint32_t f : link_flows_[l]) {
        if (mark_flow_[f] == mark_) continue;
        mark_flow_[f] = mark_;
        set.push_back(flows_[f].active_index);
        const RouteClass& rc = flows_[f].rc;
        for (std::uint32_t i = 0; i < rc.link_count; ++i) {
          const std::uint32_t g = links_of(rc)[i];
          if (mark_link_[g] != mark_) {
            mark_link_[g] = mark_;
            frontier.push_back(g);
          }
        }
      }
      too_big = set.size() > limit;  // merged with more since the last solve: left to a global one
    }
    comp_seeds_[c].clear();
    comp_queued_[c] = 0;
    if (too_big) continue;
    comp_changes_[c] = 0;
    if (!set.empty()) solve(set.data(), set.size(), false);
  }
  comp_queue_.clear();
}

bool NetSim::step(std::vector<Completion>& done) {
  done.clear();
  release_done_chunks();  // the flows that ended in the last step are no longer read
  std::vector<std::uint32_t> started;
  for (;;) {
    while (!ends_.empty()) {  // drop superseded completion events
      const Event& e = ends_.front();
      if (flow_state_[e.flow] == State::Active && act_ver_[flows_[e.flow].active_index] == e.version) break;
      pop_end();
    }
    const double ts = starts_.empty() ? kInf : starts_.front().time;
    const double te = ends_.empty() ? kInf : ends_.front().time;
    if (ts == kInf && te == kInf) {
      if (active_.empty()) return false;
      if (!stalled_ && changes_ == 0)
        throw std::logic_error("network model: flows in flight with no rate after a solve (a link of bandwidth 0?)");
      solve(nullptr, active_.size(), true);  // flows waiting for a share
      continue;
    }
    now_ = std::max(now_, std::min(ts, te));
    const double horizon = now_ + eps_;
    ++stats_.event_batches;
    started.clear();
    while (!starts_.empty() && starts_.front().time <= horizon) {
      const std::uint32_t f = pop_start().flow;
      Flow& fl = flows_[f];
      const RouteClass& rc = fl.rc;
      if (rc.link_count == 0) {  // nothing in the solver on its route: done once the latency is paid
        mark_done(f);
        topo_.let_go(fl.route);
        done.push_back({f, now_});
        continue;
      }
      for (std::uint32_t i = 0; i < rc.link_count; ++i) wsum_[links_of(rc)[i]] += rc.weight;
      activate(f);
      started.push_back(f);
      if (opt_.component_resolve) {
        comp_[f] = kNone;
        for (std::uint32_t i = 0; i < rc.link_count; ++i) {
          const std::uint32_t l = links_of(rc)[i];
          auto& on = link_flows_[l];
          if (!on.empty()) {
            const std::uint32_t c = comp_[on.front()];
            if (c != kNone && c < comp_size_.size()) {
              ++comp_changes_[c];
              comp_seeds_[c].push_back(l);
              if (!comp_queued_[c] && static_cast<double>(comp_changes_[c]) >=
                                          opt_.resolve_fraction * static_cast<double>(comp_size_[c])) {
                comp_queued_[c] = 1;
                comp_queue_.push_back(c);
              }
            }
          }
          flow_pos_[flow_pos_begin_[f] + i] = static_cast<std::uint32_t>(on.size());
          on.push_back(f);
        }
      }
      ++changes_;
    }
    const auto& links = topo_.links();
    while (!ends_.empty() && ends_.front().time <= horizon) {
      const Event e = pop_end();
      if (flow_state_[e.flow] != State::Active || act_ver_[flows_[e.flow].active_index] != e.version) continue;
      Flow& fl = flows_[e.flow];
      mark_done(e.flow);
      const RouteClass& rc = fl.rc;
      const double rate = act_rate_[fl.active_index];
      for (std::uint32_t i = 0; i < rc.link_count; ++i) {
        const std::uint32_t l = links_of(rc)[i];
        wsum_[l] = active_.size() > 1 ? wsum_[l] - rc.weight : 0.0;
        if (!links[l].fatpipe && l < residual_.size())
          residual_[l] = std::min(residual_[l] + rate, links[l].bandwidth);
      }
      if (opt_.component_resolve) {
        for (std::uint32_t i = 0; i < rc.link_count; ++i) {
          const std::uint32_t l = links_of(rc)[i];
          auto& on = link_flows_[l];
          const std::uint32_t at = flow_pos_[flow_pos_begin_[e.flow] + i], moved = on.back();
          on[at] = moved;
          on.pop_back();
          if (moved != e.flow) {
            const RouteClass& mrc = flows_[moved].rc;
            for (std::uint32_t j = 0; j < mrc.link_count; ++j)
              if (links_of(mrc)[j] == l) flow_pos_[flow_pos_begin_[moved] + j] = at;
          }
        }
        note_change(e.flow, comp_[e.flow]);
      }
      deactivate(fl.active_index);
      topo_.let_go(fl.route);
      done.push_back({e.flow, now_});
      ++changes_;
    }
    if (!active_.empty() &&
        (opt_.resolve_fraction <= 0 || active_at_solve_ == 0 || (opt_.solve_on_start && !started.empty()) ||
         static_cast<double>(changes_) >= opt_.resolve_fraction * static_cast<double>(active_at_solve_))) {
      if (!started.empty() || !done.empty()) solve(nullptr, active_.size(), true);
    } else {
      if (active_.empty()) {
        changes_ = 0;
        active_at_solve_ = 0;
      }
      if (residual_.size() < links.size()) {
        const std::size_t old = residual_.size();
        residual_.resize(links.size());
        for (std::size_t l = old; l < links.size(); ++l) residual_[l] = links[l].bandwidth;
      }
      for (const std::uint32_t f : started) provisional(flows_[f].active_index);
      if (opt_.component_resolve && !comp_queue_.empty()) solve_components();
    }
    if (!done.empty()) return true;
  }
}

std::vector<double> arrival_times(NetTopology& topology, const std::vector<NetMessage>& messages,
                                  const NetModelOptions& options, NetModelStats* stats) {
  NetSim sim(topology, options);
  for (const auto& m : messages) sim.post(m.src, m.dst, m.bytes, std::max(m.post, m.ready));
  std::vector<double> arrival(messages.size(), std::numeric_limits<double>::quiet_NaN());
  std::vector<NetSim::Completion> done;
  while (sim.step(done))
    for (const auto& c : done) arrival[c.flow] = c.time;
  if (stats) *stats = sim.stats();
  return arrival;
}

}  // namespace radixk::models
