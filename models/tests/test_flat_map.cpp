// FlatMap (the model engine's channel and route tables) against std::unordered_map: random
// inserts, finds and erases with colliding keys (a hash that keeps 6 bits), so probing over
// tombstones and the rebuilds (growing, and in place when tombstones fill the table) are used.
// Also ChunkedVector (the flows' and requests' array), at the end.
#include "radixk/models/flat_map.hpp"
#include "radixk/models/chunked_vector.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <stdexcept>
#include <unordered_map>
#include <utility>
#include <vector>

namespace rm = radixk::models;

namespace {
struct Key {
  std::int32_t a, b;
  bool operator==(const Key& o) const { return a == o.a && b == o.b; }
};
struct PoorHash {  // many collisions on purpose
  std::size_t operator()(const Key& k) const noexcept { return static_cast<std::size_t>((k.a * 31 + k.b) & 63); }
};
struct StdHash {
  std::size_t operator()(const Key& k) const noexcept {
    return std::hash<std::int64_t>{}((static_cast<std::int64_t>(k.a) << 32) ^ static_cast<std::uint32_t>(k.b));
  }
};
}  // namespace

TEST(FlatMap, BehavesAsUnorderedMapUnderRandomInsertFindErase) {
  rm::FlatMap<Key, std::uint32_t, PoorHash> flat;
  std::unordered_map<Key, std::uint32_t, StdHash> ref;
  std::mt19937 rng(7);
  std::size_t inserted = 0, erased = 0;
  for (int step = 0; step < 200000; ++step) {
    const Key k{static_cast<std::int32_t>(rng() % 500), static_cast<std::int32_t>(rng() % 7)};
    const unsigned op = rng() % 3;
    std::uint32_t* f = flat.find(k);
    const auto r = ref.find(k);
    ASSERT_EQ(f != nullptr, r != ref.end()) << "step " << step;
    if (f) {
      ASSERT_EQ(*f, r->second);
    }
    if (op == 0) {
      const auto [v, added] = flat.try_emplace(k, static_cast<std::uint32_t>(step));
      const auto [it, ref_added] = ref.try_emplace(k, static_cast<std::uint32_t>(step));
      ASSERT_EQ(added, ref_added);
      ASSERT_EQ(*v, it->second);
      inserted += added;
    } else if (op == 1 && f) {
      flat.erase(f);
      ref.erase(r);
      ++erased;
    } else if (op == 2 && f) {
      *f += 1;  // values are writable in place
      r->second += 1;
    }
    ASSERT_EQ(flat.size(), ref.size());
  }
  EXPECT_GT(inserted, 10000u);
  EXPECT_GT(erased, 10000u);
  for (const auto& [k, v] : ref) {
    const std::uint32_t* f = flat.find(k);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(*f, v);
  }
}

TEST(FlatMap, GrowsToManyEntries) {
  struct H {
    std::size_t operator()(std::uint64_t x) const noexcept { return static_cast<std::size_t>(x * 0x9E3779B97F4A7C15ull >> 20); }
  };
  rm::FlatMap<std::uint64_t, std::uint32_t, H> flat;
  for (std::uint32_t i = 0; i < 300000; ++i) ASSERT_TRUE(flat.try_emplace(std::uint64_t{i} << 32 | (i * 7u), i).second);
  EXPECT_EQ(flat.size(), 300000u);
  for (std::uint32_t i = 0; i < 300000; i += 997) {
    const std::uint32_t* f = flat.find(std::uint64_t{i} << 32 | (i * 7u));
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(*f, i);
  }
  EXPECT_EQ(flat.find(std::uint64_t{1} << 63), nullptr);
}

// ChunkedVector (chunked_vector.hpp), the flows' and requests' array: elements keep their index
// and their address as it grows across chunks, and clear() empties it.
TEST(ChunkedVector, GrowsAcrossChunksKeepingIndicesAndAddresses) {
  rm::ChunkedVector<std::pair<std::uint64_t, double>, 3> v;  // chunks of 8: many boundaries
  EXPECT_TRUE(v.empty());
  const auto& first = v.emplace_back(7u, 0.5);
  std::vector<const std::pair<std::uint64_t, double>*> at;
  at.push_back(&first);
  for (std::uint64_t i = 1; i < 1000; ++i) at.push_back(&v.push_back({i * 3, i * 0.25}));
  ASSERT_EQ(v.size(), 1000u);
  EXPECT_EQ(v[0].first, 7u);
  EXPECT_EQ(v[0].second, 0.5);
  for (std::uint64_t i = 1; i < 1000; ++i) {
    ASSERT_EQ(v[i].first, i * 3) << i;
    ASSERT_EQ(v[i].second, i * 0.25) << i;
    ASSERT_EQ(&v[i], at[i]) << "element " << i << " moved as the array grew";
  }
  v[999].first = 42;
  const auto& cv = v;
  EXPECT_EQ(cv[999].first, 42u);
  v.clear();
  EXPECT_EQ(v.size(), 0u);
  v.push_back({1, 2});
  EXPECT_EQ(v[0].first, 1u);
}

TEST(ChunkedVector, ReleasesAFullChunkKeepingTheOthers) {
  rm::ChunkedVector<std::uint64_t, 3> v;  // chunks of 8
  for (std::uint64_t i = 0; i < 20; ++i) v.push_back(i * 10);
  EXPECT_THROW(v.release_chunk(2), std::out_of_range);  // elements 16..19 of 8 slots: not full
  EXPECT_THROW(v.release_chunk(3), std::out_of_range);  // no such chunk
  v.release_chunk(0);
  EXPECT_FALSE(v.holds_chunk(0));
  EXPECT_TRUE(v.holds_chunk(1));
  EXPECT_TRUE(v.holds_chunk(2));
  EXPECT_EQ(v.size(), 20u);
  for (std::uint64_t i = 8; i < 20; ++i) ASSERT_EQ(v[i], i * 10) << i;
  for (std::uint64_t i = 20; i < 40; ++i) v.push_back(i * 10);  // it grows on after a release
  for (std::uint64_t i = 8; i < 40; ++i) ASSERT_EQ(v[i], i * 10) << i;
  v.release_chunk(2);
  EXPECT_FALSE(v.holds_chunk(2));
  EXPECT_EQ(v[30], 300u);
}
