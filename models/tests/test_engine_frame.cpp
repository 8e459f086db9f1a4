// simulate_frame (engine_frame.hpp): the library's round engine for every rank of a modelled
// machine on the model engine. Checked here: the final pieces tile the frame for many p
// (primes and non-powers of two, binary swap, direct-send, balancing), every byte sent is
// received, the per-round structure is the schedule's, compute charges advance the clocks, and
// runs are deterministic. Agreement with SMPI is checked by sim/tests and experiments/validate_model.py.
#include "radixk/models/engine_frame.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "radixk/ktable.hpp"
#include "radixk/ktable_json.hpp"
#include "radixk/models/synthetic.hpp"
#include "radixk/pixel.hpp"
#include "radixk/rle.hpp"
#include "radixk/schedule.hpp"

namespace rm = radixk::models;
namespace rp = radixk::platforms;
using namespace radixk;

namespace {

struct Frame {
  std::vector<EncodedImage<RGBA32F>> images;
  std::vector<std::vector<Box>> boxes;
  VisibilityOrder order = VisibilityOrder::identity(1);
};

Frame synthetic_frame(int p, ImageSize size, std::uint64_t seed, int boxes_per_rank = 1) {
  rm::SyntheticParams sp;
  sp.size = size;
  sp.p = p;
  sp.seed = seed;
  sp.boxes_per_rank = boxes_per_rank;
  Frame f;
  f.images.resize(static_cast<std::size_t>(p));
  for (int r = 0; r < p; ++r) {
    f.boxes.push_back(rm::boxes_for_rank(sp, r));
    encode_index_only(size, f.boxes.back(), f.images[static_cast<std::size_t>(r)]);
  }
  f.order = VisibilityOrder::identity(p);
  return f;
}

ComposeConfig config(const std::string& k, BalancePolicy lb = BalancePolicy::off) {
  ComposeConfig cfg;
  cfg.k = KSpec::parse(k);
  cfg.balance = lb;
  cfg.payload = PayloadWork::index_only;
  cfg.costs.per_blend = 2e-9;
  cfg.costs.per_copy = 1e-9;
  cfg.costs.per_step = 1e-8;
  cfg.costs.per_message = 1e-6;
  return cfg;
}

struct Machine {
  rp::Machine machine;
  rp::Allocation alloc;
  rm::NetTopology topo;
  Machine(const std::string& name, int p)
      : machine(rp::load_machine(name)), alloc(rp::allocate(machine, p)), topo(machine, alloc) {}
};

void expect_tiles(const std::vector<RankStats>& st, const ImageSize& size) {
  std::vector<PixelRange> r;
  for (const auto& s : st)
    if (!s.final_piece.empty()) r.push_back(s.final_piece);
  std::sort(r.begin(), r.end(), [](const PixelRange& a, const PixelRange& b) { return a.begin < b.begin; });
  std::uint64_t at = 0;
  for (const auto& x : r) {
    EXPECT_EQ(x.begin, at);
    at = x.end;
  }
  EXPECT_EQ(at, static_cast<std::uint64_t>(size.width) * static_cast<std::uint64_t>(size.height));
}

std::uint64_t sent(const std::vector<RankStats>& st) {
  std::uint64_t s = 0;
  for (const auto& x : st) s += x.bytes_sent();
  return s;
}
std::uint64_t received(const std::vector<RankStats>& st) {
  std::uint64_t s = 0;
  for (const auto& x : st) {
    for (const auto& r : x.rounds) s += r.bytes_received;
  }
  return s;
}
double slowest(const std::vector<RankStats>& st) {
  double t = 0;
  for (const auto& x : st) t = std::max(t, x.total_s);
  return t;
}

}  // namespace

TEST(EngineFrame, PiecesTileAndBytesBalanceForManyP) {
  const ImageSize size{96, 71};
  for (int p : {1, 2, 3, 5, 7, 8, 12, 13, 16, 24}) {
    for (const char* k : {"2", "4", "8", "auto"}) {
      SCOPED_TRACE("p = " + std::to_string(p) + ", k = " + k);
      Machine m("lens", p);
      Frame f = synthetic_frame(p, size, 3);
      ComposeConfig cfg = config(k);
      const std::vector<KTable> tables = builtin_ktables();
      cfg.table = &find_table(tables, "lens");
      const auto st = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cfg);
      ASSERT_EQ(st.size(), static_cast<std::size_t>(p));
      expect_tiles(st, size);
      // The fold's bytes are counted by its sender only (radixk-run adds them to the receiver).
      std::uint64_t fold = 0;
      for (const auto& x : st) fold += x.fold_bytes;
      EXPECT_EQ(sent(st), received(st) + fold);
      const Schedule s = make_schedule(cfg, p, size);
      for (const auto& x : st) {
        EXPECT_EQ(x.ks, s.ks());
        EXPECT_EQ(x.rounds.size(), static_cast<std::size_t>(s.rounds()));
      }
      if (p > 1) {
        EXPECT_GT(slowest(st), 0);
      }
    }
  }
}

TEST(EngineFrame, BalancingAndDirectSendTile) {
  const ImageSize size{128, 96};
  for (int p : {6, 8, 11, 16}) {
    SCOPED_TRACE("p = " + std::to_string(p));
    Machine m("eureka", p);
    Frame f = synthetic_frame(p, size, 5);
    ComposeConfig on = config("4", BalancePolicy::on);
    const auto st = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, on);
    expect_tiles(st, size);
    for (const auto& x : st) EXPECT_TRUE(x.balanced);
    ComposeConfig ds = config("4");
    ds.algorithm = Algorithm::direct_send;
    const auto st2 = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, ds);
    expect_tiles(st2, size);
    EXPECT_EQ(st2[0].rounds.size(), 1u);
  }
}


// Balancing with the gathered boxes shared by every rank (the default: partitions and block
// unions memoized once for all ranks) gives every rank what it gets with a copy a rank and no
// memo (share_gathers = false, as under MPI): the same pieces, partitions, bytes and times, to
// the last bit. Several boxes a rank, primes and non-powers of two, mixed k lists.
TEST(EngineFrame, SharedGathersBalanceAsACopyARankDoes) {
  const ImageSize size{160, 123};
  for (int p : {5, 12, 17, 32, 48}) {
    for (const char* k : {"2", "4", "8", "auto"}) {
      SCOPED_TRACE("p = " + std::to_string(p) + ", k = " + k);
      Machine m("lens", p);
      const Frame f = synthetic_frame(p, size, 11, 3);
      ComposeConfig cfg = config(k, BalancePolicy::on);
      const std::vector<KTable> tables = builtin_ktables();
      cfg.table = &find_table(tables, "lens");
      rm::EngineOptions shared, copies;
      copies.share_gathers = false;
      const auto a = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cfg, shared);
      const auto b = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cfg, copies);
      expect_tiles(a, size);
      ASSERT_EQ(a.size(), b.size());
      int moved = 0;  // ranks whose final piece is not the even split's: balancing did something
      const Schedule s = make_schedule(cfg, p, size);
      for (std::size_t r = 0; r < a.size(); ++r) {
        EXPECT_TRUE(a[r].balanced);
        EXPECT_EQ(a[r].final_piece, b[r].final_piece) << "rank " << r;
        EXPECT_EQ(a[r].total_s, b[r].total_s) << "rank " << r;
        EXPECT_EQ(a[r].bytes_sent(), b[r].bytes_sent()) << "rank " << r;
        ASSERT_EQ(a[r].rounds.size(), b[r].rounds.size());
        for (std::size_t i = 0; i < a[r].rounds.size(); ++i) {
          EXPECT_EQ(a[r].rounds[i].piece, b[r].rounds[i].piece) << "rank " << r << " round " << i;
          EXPECT_EQ(a[r].rounds[i].predicted_imbalance, b[r].rounds[i].predicted_imbalance);
          EXPECT_EQ(a[r].rounds[i].redistributed_bytes, b[r].rounds[i].redistributed_bytes);
        }
        const int v = f.order.position_of(static_cast<int>(r));
        if (s.participates(v) && !a[r].rounds.empty() &&
            a[r].rounds[0].piece != s.piece(v, 0, s.index_in_group(v, 0), size))
          ++moved;
      }
      if (p > 1) {
        EXPECT_GT(moved, 0) << "no partition differs from the even split: the comparison shows nothing";
      }
    }
  }
}
// The consuming overload hands each rank's input to its compositor, which frees the input's
// index once round 0 has cut it (and every round's pieces as soon as they are read): the same
// frame as the copying one, to the last bit, with the inputs left empty. Under AddressSanitizer
// a read of a freed index fails here.
TEST(EngineFrame, ConsumingTheInputsChangesNothingAndEmptiesThem) {
  const ImageSize size{160, 123};
  const std::vector<KTable> tables = builtin_ktables();
  for (int p : {1, 5, 12, 17, 32, 48}) {
    for (const char* k : {"2", "4", "auto"}) {
      for (const int variant : {0, 1, 2}) {  // lb off, lb on, interlaced rows
        SCOPED_TRACE("p = " + std::to_string(p) + ", k = " + k + ", variant " + std::to_string(variant));
        Machine m("lens", p);
        const Frame f = synthetic_frame(p, size, 5, 2);
        ComposeConfig cfg = config(k, variant == 1 ? BalancePolicy::on : BalancePolicy::off);
        cfg.table = &find_table(tables, "lens");
        if (variant == 2) cfg.interlace = Interlace::rows(3);
        const auto a = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cfg);
        std::vector<EncodedImage<RGBA32F>> given;
        for (const auto& img : f.images) {
          given.emplace_back();
          given.back().assign(img.view(), PayloadWork::index_only);
        }
        const auto b = rm::simulate_frame<RGBA32F>(m.topo, std::move(given), f.boxes, f.order, cfg);
        expect_tiles(b, size);
        ASSERT_EQ(a.size(), b.size());
        for (std::size_t r = 0; r < a.size(); ++r) {
          EXPECT_EQ(a[r].final_piece, b[r].final_piece) << "rank " << r;
          EXPECT_EQ(a[r].total_s, b[r].total_s) << "rank " << r;
          EXPECT_EQ(a[r].bytes_sent(), b[r].bytes_sent()) << "rank " << r;
          EXPECT_EQ(a[r].balanced, b[r].balanced) << "rank " << r;
          ASSERT_EQ(a[r].rounds.size(), b[r].rounds.size());
          for (std::size_t i = 0; i < a[r].rounds.size(); ++i) {
            EXPECT_EQ(a[r].rounds[i].blended, b[r].rounds[i].blended) << "rank " << r << " round " << i;
            EXPECT_EQ(a[r].rounds[i].copied, b[r].rounds[i].copied) << "rank " << r << " round " << i;
            EXPECT_EQ(a[r].rounds[i].bytes_received, b[r].rounds[i].bytes_received) << "rank " << r << " round " << i;
          }
        }
        for (std::size_t r = 0; r < given.size(); ++r) {
          EXPECT_TRUE(given[r].runs().empty()) << "rank " << r << "'s input was not handed over";
        }
        EXPECT_GT(f.images.front().runs().size(), 0u);  // (the copies were of something)
      }
    }
  }
}

TEST(EngineFrame, ComputeChargesAdvanceTheClockAndRunsRepeat) {
  const int p = 16;
  const ImageSize size{256, 192};
  Machine m("intrepid", p);
  Frame f = synthetic_frame(p, size, 7);
  ComposeConfig cheap = config("4");
  ComposeConfig dear = cheap;
  dear.costs.per_blend *= 100;
  dear.costs.per_copy *= 100;
  const auto a = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cheap);
  const auto b = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cheap);
  const auto c = rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, dear);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t r = 0; r < a.size(); ++r) {
    EXPECT_EQ(a[r].total_s, b[r].total_s) << "rank " << r;  // deterministic
    EXPECT_EQ(a[r].bytes_sent(), c[r].bytes_sent());        // costs move no bytes
  }
  EXPECT_GT(slowest(c), slowest(a));
  double compute_a = 0, compute_c = 0;
  for (std::size_t r = 0; r < a.size(); ++r) {
    compute_a += a[r].compute_s();
    compute_c += c[r].compute_s();
  }
  EXPECT_GT(compute_c, 50 * compute_a);
}

TEST(EngineFrame, RefusesTheRealPayload) {
  Machine m("lens", 2);
  Frame f = synthetic_frame(2, ImageSize{16, 16}, 1);
  ComposeConfig cfg = config("2");
  cfg.payload = PayloadWork::pixels;
  try {
    rm::simulate_frame<RGBA32F>(m.topo, f.images, f.boxes, f.order, cfg);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--engine smpi"), std::string::npos) << e.what();
  }
}
