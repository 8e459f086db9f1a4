#include "radixk/visibility_order.hpp"

#include "radixk/types.hpp"

namespace radixk {

namespace {

void check_p(int p) {
  if (p < 1) throw Error("visibility order over p = " + std::to_string(p) + " ranks: p must be at least 1");
}

// SplitMix64 finalizer: a bijective 64-bit mixer.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

constexpr int kFeistelRounds = 6;

}  // namespace

VisibilityOrder VisibilityOrder::identity(int p) {
  check_p(p);
  return VisibilityOrder(Kind::identity, p);
}

VisibilityOrder VisibilityOrder::reverse(int p) {
  check_p(p);
  return VisibilityOrder(Kind::reverse, p);
}

VisibilityOrder VisibilityOrder::random(int p, std::uint64_t seed) {
  check_p(p);
  VisibilityOrder o(Kind::random, p);
  int bits = 0;
  while ((std::uint64_t{1} << bits) < static_cast<std::uint64_t>(p)) ++bits;
  o.half_bits_ = (bits + 1) / 2;
  // Key depends on p as well, so orders for different p are unrelated.
  o.key_ = mix64(seed ^ mix64(static_cast<std::uint64_t>(p)));
  return o;
}

VisibilityOrder VisibilityOrder::from_ranks(std::vector<int> ranks) {
  if (ranks.empty()) throw Error("explicit visibility order is empty: list every rank 0..p-1 once, front to back");
  if (ranks.size() > static_cast<std::size_t>(INT32_MAX))
    throw Error("explicit visibility order has " + std::to_string(ranks.size()) + " entries, more than an int can count");
  const int p = static_cast<int>(ranks.size());
  auto inverse = std::make_shared<std::vector<int>>(ranks.size(), -1);
  for (int i = 0; i < p; ++i) {
    const int r = ranks[static_cast<std::size_t>(i)];
    if (r < 0 || r >= p)
      throw Error("explicit visibility order: position " + std::to_string(i) + " holds rank " + std::to_string(r) +
                  ", outside [0, " + std::to_string(p) + "); the order must be a permutation of 0..p-1");
    int& seen = (*inverse)[static_cast<std::size_t>(r)];
    if (seen >= 0)
      throw Error("explicit visibility order: rank " + std::to_string(r) + " appears at positions " +
                  std::to_string(seen) + " and " + std::to_string(i) +
                  "; the order must list each rank 0..p-1 exactly once");
    seen = i;
  }
  VisibilityOrder o(Kind::explicit_list, p);
  o.rank_at_ = std::make_shared<const std::vector<int>>(std::move(ranks));
  o.position_of_ = std::move(inverse);
  return o;
}

VisibilityOrder VisibilityOrder::from_map(std::shared_ptr<const OrderMap> map) {
  if (!map) throw Error("computed visibility order: no map given");
  const int p = map->size();
  if (p < 1) throw Error("computed visibility order: size " + std::to_string(p) + " must be at least 1");
  VisibilityOrder o(Kind::computed, p);
  o.map_ = std::move(map);
  return o;
}

VisibilityOrder VisibilityOrder::from_name(const std::string& name, int p, std::uint64_t seed) {
  if (name == "rank") return identity(p);
  if (name == "reverse") return reverse(p);
  if (name == "random") return random(p, seed);
  throw Error("unknown visibility order \"" + name + "\": use rank, reverse or random (or pass an explicit order)");
}

std::string VisibilityOrder::name() const {
  switch (kind_) {
    case Kind::identity: return "rank";
    case Kind::reverse: return "reverse";
    case Kind::random: return "random";
    case Kind::explicit_list: return "explicit";
    case Kind::computed: return "computed";
  }
  return "explicit";
}

std::uint64_t VisibilityOrder::round_function(std::uint64_t half, int round) const {
  const std::uint64_t mask = (std::uint64_t{1} << half_bits_) - 1;
  return mix64(key_ + mix64(half ^ (static_cast<std::uint64_t>(round) << 40))) & mask;
}

// Balanced Feistel network on 2 * half_bits_ bits: (L, R) -> (R, L ^ f(R)).
std::uint64_t VisibilityOrder::feistel(std::uint64_t x) const {
  const std::uint64_t mask = (std::uint64_t{1} << half_bits_) - 1;
  std::uint64_t l = x >> half_bits_, r = x & mask;
  for (int i = 0; i < kFeistelRounds; ++i) {
    const std::uint64_t nl = r;
    r = l ^ round_function(r, i);
    l = nl;
  }
  return (l << half_bits_) | r;
}

// Inverse: (L', R') -> (R' ^ f(L'), L'), rounds in reverse.
std::uint64_t VisibilityOrder::feistel_inverse(std::uint64_t x) const {
  const std::uint64_t mask = (std::uint64_t{1} << half_bits_) - 1;
  std::uint64_t l = x >> half_bits_, r = x & mask;
  for (int i = kFeistelRounds - 1; i >= 0; --i) {
    const std::uint64_t pr = l;
    l = r ^ round_function(l, i);
    r = pr;
  }
  return (l << half_bits_) | r;
}

int VisibilityOrder::rank_at(int position) const {
  if (position < 0 || position >= p_)
    throw Error("visibility order position " + std::to_string(position) + " is outside [0, " + std::to_string(p_) +
                ")");
  switch (kind_) {
    case Kind::identity: return position;
    case Kind::reverse: return p_ - 1 - position;
    case Kind::random: {
      // Cycle walking: the Feistel permutation maps the 4^h domain onto
      // itself; following its cycle from a value < p always returns below p.
      std::uint64_t x = static_cast<std::uint64_t>(position);
      do x = feistel(x);
      while (x >= static_cast<std::uint64_t>(p_));
      return static_cast<int>(x);
    }
    case Kind::explicit_list: return (*rank_at_)[static_cast<std::size_t>(position)];
    case Kind::computed: return map_->rank_at(position);
  }
  return position;
}

int VisibilityOrder::position_of(int rank) const {
  if (rank < 0 || rank >= p_)
    throw Error("visibility order rank " + std::to_string(rank) + " is outside [0, " + std::to_string(p_) + ")");
  switch (kind_) {
    case Kind::identity: return rank;
    case Kind::reverse: return p_ - 1 - rank;
    case Kind::random: {
      std::uint64_t x = static_cast<std::uint64_t>(rank);
      do x = feistel_inverse(x);
      while (x >= static_cast<std::uint64_t>(p_));
      return static_cast<int>(x);
    }
    case Kind::explicit_list: return (*position_of_)[static_cast<std::size_t>(rank)];
    case Kind::computed: return map_->position_of(rank);
  }
  return rank;
}

}  // namespace radixk
