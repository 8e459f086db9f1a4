// The visibility order: a permutation of the p ranks listed front to back
// (position 0 is nearest the viewer). Pure C++, no MPI.
//
// The schedule (schedule.hpp) forms its groups over positions in this order,
// not over raw ranks, so every partial composite is a contiguous block of the
// order and the non-commutative "over" operator is applied correctly for any
// order. A partner's rank is order.rank_at(position).
//
// Memory: at 32K ranks every rank lives in one SMPI address space, so a
// p-sized array per rank costs p^2 in total. The generated orders (identity,
// reverse, random) therefore hold O(1) state and compute rank_at and
// position_of pointwise. A computed order (from_map) asks an immutable
// OrderMap, for example a kd tree that walks its splits for the view in
// O(log p) and O(1) memory. Only an explicit order stores the permutation and
// its inverse (2p ints); the storage of both is shared between copies and
// never modified after construction.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace radixk {

/// A permutation computed pointwise: what a renderer's kd tree gives for a view
/// without listing all p ranks. Both functions must be inverses of each other
/// on [0, size()); they are called concurrently from every simulated rank, so
/// an implementation must not modify any state.
class OrderMap {
 public:
  virtual ~OrderMap() = default;
  virtual int size() const = 0;
  /// Rank at `position` (0 = front), position in [0, size()).
  virtual int rank_at(int position) const = 0;
  /// Position of `rank`, rank in [0, size()).
  virtual int position_of(int rank) const = 0;
};

class VisibilityOrder {
 public:
  enum class Kind { identity, reverse, random, explicit_list, computed };

  /// Rank r at position r ("--order rank").
  static VisibilityOrder identity(int p);
  /// Rank p-1-r at position r.
  static VisibilityOrder reverse(int p);
  /// A pseudo-random permutation determined by (p, seed): a keyed 6-round
  /// Feistel network on the smallest even-bit domain 4^h >= p, restricted to
  /// [0, p) by cycle walking. Expected cost of rank_at / position_of: fewer
  /// than 4 Feistel evaluations (the domain is less than 4p); O(1) memory.
  static VisibilityOrder random(int p, std::uint64_t seed);
  /// An explicit order: ranks_front_to_back[i] is the rank at position i.
  /// Throws Error unless it is a permutation of 0..p-1 (p = its length >= 1),
  /// naming the first offending entry.
  static VisibilityOrder from_ranks(std::vector<int> ranks_front_to_back);
  /// A computed order: rank_at and position_of ask `map` (shared, immutable).
  /// Throws Error if map is null or its size is < 1. Not checked to be a
  /// permutation (that would cost O(p)); test the map itself.
  static VisibilityOrder from_map(std::shared_ptr<const OrderMap> map);
  /// By name, as on the command line: "rank", "reverse" or "random" (seed is
  /// used only by "random"). Throws Error naming the unknown name.
  static VisibilityOrder from_name(const std::string& name, int p, std::uint64_t seed);

  int size() const { return p_; }
  Kind kind() const { return kind_; }
  /// "rank", "reverse", "random", "explicit" or "computed".
  std::string name() const;

  /// Rank at `position` (0 = front). Throws Error if position is outside [0, p).
  int rank_at(int position) const;
  /// Position of `rank` in the order. Throws Error if rank is outside [0, p).
  int position_of(int rank) const;

 private:
  VisibilityOrder(Kind kind, int p) : kind_(kind), p_(p) {}
  std::uint64_t feistel(std::uint64_t x) const;
  std::uint64_t feistel_inverse(std::uint64_t x) const;
  std::uint64_t round_function(std::uint64_t half, int round) const;

  Kind kind_ = Kind::identity;
  int p_ = 0;
  // random: key and the half-width (bits) of the Feistel domain.
  std::uint64_t key_ = 0;
  int half_bits_ = 0;
  // explicit: the permutation and its inverse (shared, immutable).
  std::shared_ptr<const std::vector<int>> rank_at_;
  std::shared_ptr<const std::vector<int>> position_of_;
  // computed: the map.
  std::shared_ptr<const OrderMap> map_;
};

}  // namespace radixk
