#include "radixk/visibility_order.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "radixk/types.hpp"

using namespace radixk;

namespace {

// rank_at is a bijection on [0, p) and position_of is its inverse.
void check_bijection(const VisibilityOrder& o) {
  const int p = o.size();
  std::vector<char> seen(static_cast<std::size_t>(p), 0);
  for (int i = 0; i < p; ++i) {
    const int r = o.rank_at(i);
    ASSERT_GE(r, 0) << o.name() << " p=" << p;
    ASSERT_LT(r, p) << o.name() << " p=" << p;
    ASSERT_FALSE(seen[static_cast<std::size_t>(r)]) << o.name() << " p=" << p << " rank " << r << " twice";
    seen[static_cast<std::size_t>(r)] = 1;
    ASSERT_EQ(o.position_of(r), i) << o.name() << " p=" << p;
  }
}

}  // namespace

TEST(VisibilityOrder, GeneratedOrdersAreBijectionsUpTo2048) {
  for (int p = 1; p <= 2048; ++p) {
    check_bijection(VisibilityOrder::identity(p));
    check_bijection(VisibilityOrder::reverse(p));
    for (std::uint64_t seed : {0ull, 1ull, 12345ull, 0xdeadbeefcafef00dull}) check_bijection(VisibilityOrder::random(p, seed));
    if (HasFatalFailure()) return;
  }
}

TEST(VisibilityOrder, LargeRandomIsABijection) {
  for (int p : {32768, 32767, 30000, 65537}) check_bijection(VisibilityOrder::random(p, 42));
}

TEST(VisibilityOrder, KnownValues) {
  const auto id = VisibilityOrder::identity(5);
  const auto rev = VisibilityOrder::reverse(5);
  EXPECT_EQ(id.rank_at(3), 3);
  EXPECT_EQ(rev.rank_at(0), 4);
  EXPECT_EQ(rev.position_of(4), 0);
  EXPECT_EQ(id.name(), "rank");
  EXPECT_EQ(rev.name(), "reverse");
  EXPECT_EQ(VisibilityOrder::random(5, 1).name(), "random");
  EXPECT_EQ(VisibilityOrder::from_name("reverse", 7, 0).rank_at(0), 6);
  EXPECT_EQ(VisibilityOrder::from_name("rank", 7, 0).kind(), VisibilityOrder::Kind::identity);
}

TEST(VisibilityOrder, RandomIsDeterministicAndSeedDependent) {
  const int p = 1000;
  const auto a = VisibilityOrder::random(p, 9), b = VisibilityOrder::random(p, 9), c = VisibilityOrder::random(p, 10);
  int same_ab = 0, same_ac = 0, fixed = 0;
  for (int i = 0; i < p; ++i) {
    same_ab += a.rank_at(i) == b.rank_at(i);
    same_ac += a.rank_at(i) == c.rank_at(i);
    fixed += a.rank_at(i) == i;
  }
  EXPECT_EQ(same_ab, p);
  // A random permutation agrees with another, or with the identity, at about
  // one place on average; 20 would be far in the tail.
  EXPECT_LT(same_ac, 20);
  EXPECT_LT(fixed, 20);
  // Copies are cheap and equal.
  const VisibilityOrder copy = a;
  EXPECT_EQ(copy.rank_at(17), a.rank_at(17));
}

TEST(VisibilityOrder, ExplicitOrder) {
  const auto o = VisibilityOrder::from_ranks({2, 0, 3, 1});
  EXPECT_EQ(o.size(), 4);
  EXPECT_EQ(o.kind(), VisibilityOrder::Kind::explicit_list);
  EXPECT_EQ(o.name(), "explicit");
  EXPECT_EQ(o.rank_at(0), 2);
  EXPECT_EQ(o.position_of(1), 3);
  check_bijection(o);
  std::vector<int> big(3000);
  for (int i = 0; i < 3000; ++i) big[static_cast<std::size_t>(i)] = VisibilityOrder::random(3000, 5).rank_at(i);
  check_bijection(VisibilityOrder::from_ranks(big));
}

namespace {
// A computed order: position i holds rank (a * i) mod p, a coprime to p.
class Multiplicative final : public OrderMap {
 public:
  Multiplicative(int p, int a, int a_inverse) : p_(p), a_(a), inv_(a_inverse) {}
  int size() const override { return p_; }
  int rank_at(int position) const override { return static_cast<int>(1LL * a_ * position % p_); }
  int position_of(int rank) const override { return static_cast<int>(1LL * inv_ * rank % p_); }

 private:
  int p_, a_, inv_;
};
}  // namespace

TEST(VisibilityOrder, ComputedOrderAsksItsMap) {
  const auto o = VisibilityOrder::from_map(std::make_shared<const Multiplicative>(7, 3, 5));  // 3 * 5 = 15 = 1 mod 7
  EXPECT_EQ(o.kind(), VisibilityOrder::Kind::computed);
  EXPECT_EQ(o.name(), "computed");
  EXPECT_EQ(o.size(), 7);
  EXPECT_EQ(o.rank_at(1), 3);
  EXPECT_EQ(o.rank_at(3), 2);
  EXPECT_EQ(o.position_of(2), 3);
  check_bijection(o);
  const VisibilityOrder copy = o;  // copies share the map
  EXPECT_EQ(copy.rank_at(6), 4);
  EXPECT_THROW(o.rank_at(7), Error);
  EXPECT_THROW(o.position_of(-1), Error);
  EXPECT_THROW(VisibilityOrder::from_map(nullptr), Error);
  EXPECT_THROW(VisibilityOrder::from_map(std::make_shared<const Multiplicative>(0, 1, 1)), Error);
}

TEST(VisibilityOrder, Errors) {
  auto msg = [](auto f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string m = msg([] { VisibilityOrder::from_ranks({0, 2, 2}); });
  EXPECT_NE(m.find("rank 2 appears at positions 1 and 2"), std::string::npos) << m;
  m = msg([] { VisibilityOrder::from_ranks({0, 3, 1}); });
  EXPECT_NE(m.find("position 1 holds rank 3"), std::string::npos) << m;
  m = msg([] { VisibilityOrder::from_ranks({0, -1}); });
  EXPECT_NE(m.find("rank -1"), std::string::npos) << m;
  EXPECT_THROW(VisibilityOrder::from_ranks({}), Error);
  m = msg([] { VisibilityOrder::from_name("kd", 4, 0); });
  EXPECT_NE(m.find("\"kd\""), std::string::npos) << m;
  EXPECT_THROW(VisibilityOrder::identity(0), Error);
  EXPECT_THROW(VisibilityOrder::random(-1, 0), Error);
  const auto o = VisibilityOrder::random(10, 3);
  EXPECT_THROW(o.rank_at(10), Error);
  EXPECT_THROW(o.position_of(-1), Error);
}
