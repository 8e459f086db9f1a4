// frame_results.hpp: the aggregation over ranks that radixk-run does with MPI reductions and
// the model engine over its vector of ranks (the same tally, combine and finish), on hand-made
// per-rank statistics with known maxima and sums.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "frame_results.hpp"

namespace {

// The fields of the compositor's RankStats / RoundStats the aggregation reads.
struct Round {
  double compute_s = 0, wait_s = 0, send_s = 0, redistribute_s = 0, predicted_imbalance = 1;
  std::uint64_t work = 0, messages_sent = 0, bytes_sent = 0, bytes_raw = 0, bytes_received = 0,
                redistributed_bytes = 0, blended = 0, copied = 0, announcements = 0;
};
struct Stats {
  std::vector<Round> rounds;
  double total_s = 0, gather_s = 0, interlace_s = 0, restore_s = 0, validate_s = 0, L_s = 0, gather_boxes_s = 0;
  std::uint64_t fold_bytes = 0, restore_bytes = 0;
  bool participant = true, balanced = false;
  double L = -1;
  std::vector<int> ks;
};

Stats rank(double total, double compute0, std::uint64_t work0, std::uint64_t bytes0, std::uint64_t fold) {
  Stats s;
  s.ks = {2, 2};
  s.total_s = total;
  s.validate_s = 0.001;
  s.L_s = 0.002;
  s.fold_bytes = fold;
  Round a, b;
  a.compute_s = compute0;
  a.wait_s = 0.5 * compute0;
  a.work = work0;
  a.messages_sent = 1;
  a.bytes_sent = bytes0;
  a.bytes_received = bytes0;
  a.blended = work0;
  a.announcements = 1;
  b.compute_s = 0.1;
  b.redistribute_s = 0.01;
  b.redistributed_bytes = 7;
  b.work = 10;
  b.predicted_imbalance = 1.25;
  s.rounds = {a, b};
  return s;
}

TEST(FrameResults, AggregateTakesMaximaAndSumsOverRanks) {
  std::vector<Stats> all = {rank(1.0, 0.2, 100, 1000, 0), rank(3.0, 0.4, 300, 2000, 50), rank(2.0, 0.6, 200, 3000, 0)};
  all[0].L = 0.4;
  all[0].balanced = true;
  all[2].participant = false;  // folded away: not in the mean work
  all[2].rounds[0].work = 0;
  all[2].rounds[1].work = 0;
  const radixk::sim::Aggregate a = radixk::sim::aggregate_ranks(all, 0.0);
  EXPECT_DOUBLE_EQ(a.total_max, 3.0);
  EXPECT_DOUBLE_EQ(a.phases.frame_s, 3.0);
  EXPECT_DOUBLE_EQ(a.phases.setup_s, 0.003);
  EXPECT_DOUBLE_EQ(a.phases.redistribute_s, 0.01);
  EXPECT_DOUBLE_EQ(a.phases.rounds_s, 3.0 - 0.003 - 0.01);
  EXPECT_NEAR(a.compute_sum, 0.2 + 0.4 + 0.6 + 3 * 0.1, 1e-12);
  EXPECT_NEAR(a.wait_sum, 0.6, 1e-12);
  EXPECT_EQ(a.messages, 3u);
  EXPECT_EQ(a.bytes_sent, 6000u + 3 * 7 + 50);  // rounds + redistribution + fold
  EXPECT_EQ(a.bytes_received, 6000u + 50);      // the fold's receiver counts what was sent
  EXPECT_EQ(a.announcements, 3u);
  EXPECT_EQ(a.blended, 600u);
  EXPECT_DOUBLE_EQ(a.predicted_imbalance, 1.25);
  // Round 0: max work 300 over the mean of the 2 participants' (100 + 300) / 2.
  EXPECT_DOUBLE_EQ(a.rounds[0]["measured_imbalance"].get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(a.measured_imbalance, 1.5);
  EXPECT_DOUBLE_EQ(a.rounds[0]["compute_max_s"].get<double>(), 0.6);
  EXPECT_EQ(a.rounds[1]["redistributed_bytes"].get<unsigned long long>(), 21u);
  EXPECT_EQ(a.rounds[1]["k"].get<int>(), 2);
  // Rank 0's decision, shared by every rank.
  EXPECT_DOUBLE_EQ(a.L, 0.4);
  EXPECT_TRUE(a.balanced);
  EXPECT_DOUBLE_EQ(a.redistribute_max, 0.01);
}

TEST(FrameResults, CombineIsOrderFree) {
  const Stats a = rank(1.0, 0.2, 100, 1000, 0), b = rank(3.0, 0.4, 300, 2000, 50);
  radixk::sim::FrameTally ab = radixk::sim::tally(a, 0.0), ba = radixk::sim::tally(b, 0.0);
  radixk::sim::combine(ab, radixk::sim::tally(b, 0.0));
  radixk::sim::combine(ba, radixk::sim::tally(a, 0.0));
  EXPECT_EQ(ab.mx, ba.mx);
  EXPECT_EQ(ab.sm, ba.sm);
  EXPECT_EQ(ab.cnt, ba.cnt);
}

TEST(FrameResults, RanksWithAnotherScheduleAreRefused) {
  Stats a = rank(1.0, 0.2, 100, 1000, 0), b = a;
  b.rounds.pop_back();
  EXPECT_THROW(radixk::sim::aggregate_ranks(std::vector<Stats>{a, b}, 0.0), radixk::Error);
}

TEST(FrameResults, RangesTile) {
  using R = std::vector<std::pair<unsigned long long, unsigned long long>>;
  R ok = {{5, 10}, {0, 5}, {7, 7}};
  EXPECT_TRUE(radixk::sim::ranges_tile(ok, 10));
  R gap = {{0, 4}, {5, 10}};
  EXPECT_FALSE(radixk::sim::ranges_tile(gap, 10));
  R overlap = {{0, 6}, {5, 10}};
  EXPECT_FALSE(radixk::sim::ranges_tile(overlap, 10));
  R short_of_end = {{0, 9}};
  EXPECT_FALSE(radixk::sim::ranges_tile(short_of_end, 10));
}

}  // namespace
