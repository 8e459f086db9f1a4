// The model engine's world (engine.hpp): small coroutine programs on built-in machines. Message
// times are checked against the network model's batch interface (arrival_times) for the same
// messages; clocks, bytes, matching order, errors, collectives and determinism directly.
#include "radixk/models/engine.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <tuple>
#include <cstring>
#include <numeric>
#include <string>

#include "../tools/exchange_pattern.hpp"
#include "radixk/types.hpp"

namespace rm = radixk::models;
namespace rp = radixk::platforms;
using radixk::Bytes;
using radixk::Task;
using Transport = rm::ModelTransport;

namespace {

rm::EngineOptions exact() {
  rm::EngineOptions o;
  o.net.resolve_fraction = 0;  // solve at every event, as SimGrid
  return o;
}
rm::NetModelOptions exact_net() { return exact().net; }

struct Machine {
  rp::Machine machine;
  rp::Allocation alloc;
  rm::NetTopology topo;
  Machine(const std::string& name, int p)
      : machine(rp::load_machine(name)), alloc(rp::allocate(machine, p)), topo(machine, alloc) {}
};

std::vector<Task<void>> spawn(rm::ModelWorld& w, Task<void> (*program)(Transport&)) {
  std::vector<Task<void>> tasks;
  for (int r = 0; r < w.size(); ++r) tasks.push_back(program(w.transport(r)));
  return tasks;
}

std::vector<double> clocks(rm::ModelWorld& w) {
  std::vector<double> c;
  for (int r = 0; r < w.size(); ++r) c.push_back(w.transport(r).now());
  return c;
}

// ---- programs ----

constexpr std::size_t kPing = 300000;

// An awaiter moved through a helper before it is awaited (its blocking request moves with it).
Transport::Awaiter pass(Transport::Awaiter a) { return a; }

Task<void> ping_pong(Transport& t) {
  std::vector<unsigned char> buf(kPing);
  if (t.rank() == 0) {
    for (std::size_t i = 0; i < buf.size(); ++i) buf[i] = static_cast<unsigned char>(i * 7);
    co_await t.send(buf.data(), buf.size(), 1, 5);
    std::vector<unsigned char> back(kPing, 0);
    co_await t.recv(back.data(), back.size(), 1, 6);
    for (std::size_t i = 0; i < back.size(); ++i)
      if (back[i] != static_cast<unsigned char>(i * 7 + 1)) throw radixk::Error("ping-pong: wrong byte back");
  } else if (t.rank() == 1) {
    co_await pass(t.recv(buf.data(), buf.size(), 0, 5));
    for (auto& b : buf) b = static_cast<unsigned char>(b + 1);
    co_await t.send(buf.data(), buf.size(), 0, 6);
  }
}

// Each rank computes (charges) for r + 1 microseconds, then sends to r + 1 and receives from r - 1.
constexpr double kCharge = 1e-6;
std::size_t ring_bytes(int r) { return 1000 + 40000 * static_cast<std::size_t>(r % 5); }

Task<void> ring(Transport& t) {
  const int p = t.size(), r = t.rank();
  t.charge(kCharge * (r + 1));
  std::vector<char> out(ring_bytes(r), static_cast<char>(r)), in(ring_bytes((r + p - 1) % p) + 10, -1);
  Transport::Request reqs[2];
  t.irecv(in.data(), in.size(), (r + p - 1) % p, 0, &reqs[1]);
  t.isend(out.data(), out.size(), (r + 1) % p, 0, &reqs[0]);
  co_await t.wait_all(2, reqs, 0);
  if (!(reqs[0] == Transport::null_request()) || !(reqs[1] == Transport::null_request()))
    throw radixk::Error("ring: wait_all left a request active");
  if (in[0] != static_cast<char>((r + p - 1) % p) || in[ring_bytes((r + p - 1) % p)] != -1)
    throw radixk::Error("ring: wrong bytes");
}

std::size_t a2a_bytes(int s, int d) { return 2000 + 9000 * static_cast<std::size_t>((s * 7 + d * 3) % 11); }

// Every rank receives from every other with wait_any; records (source, clock) in order.
struct A2aLog {
  std::vector<std::vector<std::pair<int, double>>> got;
};
Task<void> all_to_all(Transport& t, A2aLog& log) {
  const int p = t.size(), r = t.rank();
  std::vector<std::vector<char>> in(static_cast<std::size_t>(p)), out(static_cast<std::size_t>(p));
  std::vector<Transport::Request> recvs(static_cast<std::size_t>(p)), sends(static_cast<std::size_t>(p));
  for (int s = 0; s < p; ++s) {
    if (s == r) continue;
    in[static_cast<std::size_t>(s)].assign(a2a_bytes(s, r), 0);
    t.irecv(in[static_cast<std::size_t>(s)].data(), in[static_cast<std::size_t>(s)].size(), s, 3,
            &recvs[static_cast<std::size_t>(s)]);
  }
  for (int d = 0; d < p; ++d) {
    if (d == r) continue;
    out[static_cast<std::size_t>(d)].assign(a2a_bytes(r, d), static_cast<char>(r + 1));
    t.isend(out[static_cast<std::size_t>(d)].data(), out[static_cast<std::size_t>(d)].size(), d, 3,
            &sends[static_cast<std::size_t>(d)]);
  }
  for (;;) {
    int idx = -1;
    Transport::Status st;
    co_await t.wait_any(p, recvs.data(), &idx, &st, 0);
    if (idx == Transport::undefined) break;
    if (st.source != idx || st.tag != 3 || t.count(st) != a2a_bytes(idx, r) ||
        in[static_cast<std::size_t>(idx)][0] != static_cast<char>(idx + 1))
      throw radixk::Error("all-to-all: wrong status or bytes");
    log.got[static_cast<std::size_t>(r)].push_back({idx, t.now()});
  }
  co_await t.wait_all(p, sends.data(), 0);
}

std::vector<rm::NetMessage> a2a_messages(int p) {
  std::vector<rm::NetMessage> msgs;
  for (int s = 0; s < p; ++s)
    for (int d = 0; d < p; ++d)
      if (s != d) msgs.push_back({s, d, static_cast<double>(a2a_bytes(s, d)), 0, 0});
  return msgs;
}

}  // namespace

TEST(ModelEngine, PingPongTimesAreTheNetworkModels) {
  Machine m("intrepid", 64);
  rm::ModelWorld w(m.topo, 8, exact());
  auto tasks = spawn(w, ping_pong);
  w.run(tasks);
  const double t1 = rm::arrival_times(m.topo, {{0, 1, kPing, 0, 0}}, exact_net())[0];
  const double t2 = rm::arrival_times(m.topo, {{1, 0, kPing, t1, t1}}, exact_net())[0];
  EXPECT_GT(t1, 0);
  EXPECT_DOUBLE_EQ(w.transport(1).now(), t2);  // its send completes when rank 0 has the bytes
  EXPECT_DOUBLE_EQ(w.transport(0).now(), t2);
  EXPECT_EQ(w.transport(2).now(), 0.0);  // idle ranks never move
  EXPECT_EQ(w.stats().flows, 2u);
}

TEST(ModelEngine, ChargesAdvanceTheClockAndMessagesStartWhenBothSidesArePosted) {
  Machine m("lens", 64);
  const int p = 32;  // two lens nodes: on-node and NIC messages
  rm::ModelWorld w(m.topo, p, exact());
  auto tasks = spawn(w, ring);
  w.run(tasks);
  std::vector<rm::NetMessage> msgs;
  for (int r = 0; r < p; ++r)
    msgs.push_back({r, (r + 1) % p, static_cast<double>(ring_bytes(r)), kCharge * (r + 1), kCharge * ((r + 1) % p + 1)});
  const auto arr = rm::arrival_times(m.topo, msgs, exact_net());
  for (int r = 0; r < p; ++r) {
    const double in = arr[static_cast<std::size_t>((r + p - 1) % p)], out = arr[static_cast<std::size_t>(r)];
    EXPECT_DOUBLE_EQ(w.transport(r).now(), std::max({kCharge * (r + 1), in, out})) << "rank " << r;
    EXPECT_GT(w.transport(r).now(), kCharge * (r + 1)) << "rank " << r;
  }
}

TEST(ModelEngine, WaitAnyReturnsArrivalsInTimeOrderAtTheModelsTimes) {
  Machine m("intrepid", 64);
  const int p = 16;
  rm::ModelWorld w(m.topo, p, exact());
  A2aLog log;
  log.got.resize(p);
  std::vector<Task<void>> tasks;
  for (int r = 0; r < p; ++r) tasks.push_back(all_to_all(w.transport(r), log));
  w.run(tasks);
  const auto msgs = a2a_messages(p);
  const auto arr = rm::arrival_times(m.topo, msgs, exact_net());
  std::size_t checked = 0;
  for (int r = 0; r < p; ++r) {
    const auto& got = log.got[static_cast<std::size_t>(r)];
    ASSERT_EQ(got.size(), static_cast<std::size_t>(p - 1));
    double last = 0;
    for (const auto& [src, clock] : got) {
      std::size_t i = 0;
      while (!(msgs[i].src == src && msgs[i].dst == r)) ++i;
      // The engine posts the flows in matching order, the batch in list order: the solver adds
      // shares in another order, so the last bits may differ.
      EXPECT_NEAR(clock, arr[i], 1e-12 * arr[i]) << src << " -> " << r;
      EXPECT_GE(clock, last);
      last = clock;
      ++checked;
    }
  }
  EXPECT_EQ(checked, msgs.size());
  EXPECT_EQ(w.stats().flows, msgs.size());
  EXPECT_EQ(w.stats().collectives, 0u);
}

namespace {
namespace nc = radixk::netcheck;
struct Pattern {
  int k;
  long bytes;
  std::vector<std::vector<double>> ends;  // [rank][round]
};

// The k-way exchange pattern of the network model's validation against SMPI (exchange_pattern.hpp)
// as a coroutine program: per round, receive from and send to every other member of the group.
Task<void> exchange(Transport& t, Pattern& pat) {
  const auto plan = nc::rounds_of(t.rank(), t.size(), pat.k, pat.bytes);
  std::vector<char> out, in;
  std::vector<Transport::Request> reqs;
  for (std::size_t i = 0; i < plan.size(); ++i) {
    const auto& rd = plan[i];
    const int round = static_cast<int>(i);
    out.assign(static_cast<std::size_t>(2 * rd.piece + 1), 1);
    in.assign(static_cast<std::size_t>(rd.kk) * out.size(), 0);
    reqs.assign(static_cast<std::size_t>(2 * (rd.kk - 1)), Transport::null_request());
    std::size_t n = 0;
    for (int j = 1; j < rd.kk; ++j) {
      const int q = rd.peer((rd.pos + j) % rd.kk);
      t.irecv(in.data() + static_cast<std::size_t>(j) * out.size(), out.size(), q, round, &reqs[n++], Bytes::modeled);
      t.isend(out.data(), static_cast<std::size_t>(nc::message_bytes(rd.piece, true, round, t.rank(), q)), q, round,
              &reqs[n++], Bytes::modeled);
    }
    co_await t.wait_all(static_cast<int>(n), reqs.data(), 0);
    pat.ends[static_cast<std::size_t>(t.rank())].push_back(t.now());
  }
}

// The same pattern driven on NetSim directly, as the validation tool's model does
// (models/tools/netmodel_check.cpp): a rank starts a round when its previous one is done, a
// message starts when both ends have started the round.
std::vector<std::vector<double>> exchange_on_netsim(rm::NetTopology& topo, int p, int k, long bytes) {
  rm::NetSim sim(topo, exact_net());
  std::vector<std::vector<nc::RoundOf>> plan;
  for (int r = 0; r < p; ++r) plan.push_back(nc::rounds_of(r, p, k, bytes));
  const auto nrounds = plan[0].size();
  std::vector<std::size_t> cur(static_cast<std::size_t>(p), 0);
  std::vector<int> left(static_cast<std::size_t>(p), 0);
  std::vector<char> started(static_cast<std::size_t>(p), 0);
  std::vector<std::pair<int, int>> flows;
  std::vector<std::vector<double>> ends(static_cast<std::size_t>(p));
  const auto begin = [&](int r, double now) {
    const auto ur = static_cast<std::size_t>(r);
    started[ur] = 1;
    const auto& rd = plan[ur][cur[ur]];
    left[ur] += 2 * (rd.kk - 1);
    for (int j = 1; j < rd.kk; ++j) {
      const int q = rd.peer((rd.pos + j) % rd.kk);
      if (cur[static_cast<std::size_t>(q)] != cur[ur] || !started[static_cast<std::size_t>(q)]) continue;
      for (const auto& [a, b] : {std::pair{r, q}, std::pair{q, r}}) {
        sim.post(a, b, static_cast<double>(nc::message_bytes(rd.piece, true, static_cast<int>(cur[ur]), a, b)), now);
        flows.push_back({a, b});
      }
    }
  };
  for (int r = 0; r < p; ++r) begin(r, 0.0);
  std::vector<rm::NetSim::Completion> done;
  while (sim.step(done)) {
    std::vector<int> finished;
    for (const auto& c : done)
      for (const int r : {flows[c.flow].first, flows[c.flow].second})
        if (--left[static_cast<std::size_t>(r)] == 0) finished.push_back(r);
    for (const int r : finished) {
      const auto ur = static_cast<std::size_t>(r);
      ends[ur].push_back(sim.now());
      started[ur] = 0;
      if (++cur[ur] < nrounds) begin(r, sim.now());
    }
  }
  return ends;
}
}  // namespace

TEST(ModelEngine, ExchangePatternMatchesTheValidatedNetSimDriver) {
  // Ranks drift apart (unequal messages), so rounds overlap: the engine's interleaving of
  // suspended ranks must give the round ends of the driver validated against SMPI.
  for (const auto& [name, p, k, bytes] : {std::tuple{"lens", 32, 4, 1000000L}, std::tuple{"intrepid", 64, 8, 2000000L},
                                          std::tuple{"jaguar", 48, 4, 500000L}}) {
    Machine m(name, p);
    rm::ModelWorld w(m.topo, p, exact());
    Pattern pat{k, bytes, std::vector<std::vector<double>>(static_cast<std::size_t>(p))};
    std::vector<Task<void>> tasks;
    for (int r = 0; r < p; ++r) tasks.push_back(exchange(w.transport(r), pat));
    w.run(tasks);
    const auto want = exchange_on_netsim(m.topo, p, k, bytes);
    double worst = 0;
    for (int r = 0; r < p; ++r) {
      const auto ur = static_cast<std::size_t>(r);
      ASSERT_EQ(pat.ends[ur].size(), want[ur].size()) << name << " rank " << r;
      for (std::size_t i = 0; i < want[ur].size(); ++i)
        worst = std::max(worst, std::abs(pat.ends[ur][i] - want[ur][i]) / want[ur][i]);
    }
    EXPECT_LT(worst, 1e-9) << name << " p=" << p << " k=" << k;
  }
}

TEST(ModelEngine, RunsAreDeterministic) {
  Machine m("lens", 64);
  const auto once = [&](std::vector<double>& c, std::vector<std::vector<std::pair<int, double>>>& order) {
    rm::ModelWorld w(m.topo, 24);  // the default wave mode
    A2aLog log;
    log.got.resize(24);
    std::vector<Task<void>> tasks;
    for (int r = 0; r < 24; ++r) tasks.push_back(all_to_all(w.transport(r), log));
    w.run(tasks);
    c = clocks(w);
    order = log.got;
    return w.stats().resumes;
  };
  std::vector<double> c1, c2;
  std::vector<std::vector<std::pair<int, double>>> o1, o2;
  EXPECT_EQ(once(c1, o1), once(c2, o2));
  EXPECT_EQ(c1, c2);
  EXPECT_EQ(o1, o2);
}

namespace {
Task<void> modeled(Transport& t) {
  // A 1 MB modeled message from an 8-byte buffer into an 8-byte buffer: nothing is copied.
  std::int64_t word = t.rank() == 0 ? 42 : -1;
  Transport::Request req;
  Transport::Status st;
  if (t.rank() == 0) {
    t.isend(&word, 1 << 20, 1, 1, &req, Bytes::modeled);
    co_await t.wait(&req, &st);
  } else {
    t.irecv(&word, 1 << 20, 0, 1, &req, Bytes::modeled);
    co_await t.wait(&req, &st);
    if (word != -1 || t.count(st) != (1u << 20) || st.source != 0 || st.tag != 1)
      throw radixk::Error("modeled: bytes were copied or the status is wrong");
  }
}
}  // namespace

TEST(ModelEngine, ModeledMessagesCopyNothingButTakeTheirSizesTime) {
  Machine m("intrepid", 64);
  rm::ModelWorld w(m.topo, 2, exact());
  std::vector<Task<void>> tasks;
  for (int r = 0; r < 2; ++r) tasks.push_back(modeled(w.transport(r)));
  w.run(tasks);
  const double t = rm::arrival_times(m.topo, {{0, 1, 1 << 20, 0, 0}}, exact_net())[0];
  EXPECT_DOUBLE_EQ(w.transport(1).now(), t);
  EXPECT_DOUBLE_EQ(w.transport(0).now(), t);
  EXPECT_THROW(w.run(tasks), radixk::Error);  // one run per world
}

namespace {
Task<void> non_overtaking(Transport& t) {
  // Rank 0 sends three messages with tag 4 (big, small, small) and one with tag 9; rank 1
  // receives tag 9 first, then the three tag-4 ones, which must match in sending order.
  if (t.rank() == 0) {
    std::vector<char> a(500000, 'a'), b(10, 'b'), c(20, 'c'), d(5, 'd');
    Transport::Request r[4];
    t.isend(a.data(), a.size(), 1, 4, &r[0]);
    t.isend(b.data(), b.size(), 1, 4, &r[1]);
    t.isend(c.data(), c.size(), 1, 4, &r[2]);
    t.isend(d.data(), d.size(), 1, 9, &r[3]);
    co_await t.wait_all(4, r, 0);
  } else if (t.rank() == 1) {
    std::vector<char> x(500000, 0), y(500000, 0), z(500000, 0), q(5, 0);
    Transport::Status st;
    co_await t.recv(q.data(), q.size(), 0, 9);
    Transport::Request r[3];
    t.irecv(x.data(), x.size(), 0, 4, &r[0]);
    t.irecv(y.data(), y.size(), 0, 4, &r[1]);
    t.irecv(z.data(), z.size(), 0, 4, &r[2]);
    int idx = -1;
    co_await t.wait_any(3, r, &idx, &st, 0);
    // The small ones arrive first, but they are the second and third receives.
    if (idx != 1 || t.count(st) != 10 || y[0] != 'b') throw radixk::Error("non-overtaking: second receive wrong");
    co_await t.wait_all(3, r, 0);
    if (x[0] != 'a' || x[499999] != 'a' || z[0] != 'c' || z[20] != 0 || q[0] != 'd')
      throw radixk::Error("non-overtaking: messages matched out of order");
  }
}
}  // namespace

TEST(ModelEngine, MatchingIsPerSourceAndTagInPostingOrder) {
  Machine m("intrepid", 64);
  rm::ModelWorld w(m.topo, 2, exact());
  std::vector<Task<void>> tasks;
  for (int r = 0; r < 2; ++r) tasks.push_back(non_overtaking(w.transport(r)));
  EXPECT_NO_THROW(w.run(tasks));
  EXPECT_EQ(w.stats().flows, 4u);
}

namespace {
Task<void> truncated(Transport& t) {
  std::vector<char> buf(100, 1);
  if (t.rank() == 0)
    co_await t.send(buf.data(), 100, 1, 2);
  else
    co_await t.recv(buf.data(), 10, 0, 2);
}
Task<void> deadlocked(Transport& t) {
  char c = 0;
  co_await t.recv(&c, 1, 1 - t.rank(), 0);
  co_await t.send(&c, 1, 1 - t.rank(), 0);
}
Task<void> throws_on_rank_2(Transport& t) {
  co_await t.barrier();
  if (t.rank() == 2) throw radixk::Error("rank 2's own error");
  co_await t.barrier();
}
}  // namespace

TEST(ModelEngine, ErrorsNameTheRanks) {
  Machine m("intrepid", 64);
  const auto message = [&](Task<void> (*program)(Transport&), int p) -> std::string {
    rm::ModelWorld w(m.topo, p, exact());
    auto tasks = spawn(w, program);
    try {
      w.run(tasks);
    } catch (const radixk::Error& e) {
      return e.what();
    }
    return "";
  };
  const std::string trunc = message(truncated, 2);
  EXPECT_NE(trunc.find("truncated"), std::string::npos) << trunc;
  EXPECT_NE(trunc.find("100 bytes to rank 1 with tag 2"), std::string::npos) << trunc;
  const std::string dead = message(deadlocked, 2);
  EXPECT_NE(dead.find("deadlock"), std::string::npos) << dead;
  EXPECT_NE(dead.find("rank 0 waits (wait) for a receive from rank 1 tag 0"), std::string::npos) << dead;
  const std::string thrown = message(throws_on_rank_2, 4);
  EXPECT_NE(thrown.find("rank 2 failed: rank 2's own error"), std::string::npos) << thrown;
  // Bad arguments.
  rm::ModelWorld w(m.topo, 4);
  EXPECT_THROW(w.transport(4), radixk::Error);
  EXPECT_THROW(rm::ModelWorld(m.topo, 65), radixk::Error);
  std::vector<Task<void>> one;
  one.push_back(deadlocked(w.transport(0)));
  EXPECT_THROW(w.run(one), radixk::Error);  // one task for four ranks
}

namespace {
Task<void> collectives(Transport& t) {
  const int p = t.size(), r = t.rank();
  t.charge(1e-6 * r);  // arrivals spread: the collective starts at the last one
  long long in[2] = {r * 3LL, -r * 1LL}, out[2] = {0, 0};
  co_await t.allreduce_max(in, out, 2);
  if (out[0] != 3LL * (p - 1) || out[1] != 0) throw radixk::Error("allreduce_max wrong");
  double din[3] = {1.0, 0.5 * r, 2.0}, dout[3] = {};
  co_await t.allreduce_sum(din, dout, 3);
  if (dout[0] != p || dout[1] != 0.25 * p * (p - 1) || dout[2] != 2.0 * p) throw radixk::Error("allreduce_sum wrong");
  int mine = 100 + r;
  std::vector<int> all(static_cast<std::size_t>(p), -1);
  co_await t.allgather(&mine, all.data());
  for (int i = 0; i < p; ++i)
    if (all[static_cast<std::size_t>(i)] != 100 + i) throw radixk::Error("allgather wrong");
  std::vector<int> counts(static_cast<std::size_t>(p)), displs(static_cast<std::size_t>(p));
  int total = 0;
  for (int i = 0; i < p; ++i) {
    counts[static_cast<std::size_t>(i)] = i % 3;
    displs[static_cast<std::size_t>(i)] = total;
    total += i % 3;
  }
  std::vector<std::int64_t> v(static_cast<std::size_t>(r % 3), 1000LL * r), gathered(static_cast<std::size_t>(total), -1);
  co_await t.allgatherv(v.data(), r % 3, gathered.data(), counts.data(), displs.data());
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < i % 3; ++j)
      if (gathered[static_cast<std::size_t>(displs[static_cast<std::size_t>(i)] + j)] != 1000LL * i)
        throw radixk::Error("allgatherv wrong");
  co_await t.barrier();
}
Task<void> one_allreduce(Transport& t) {
  long long in = t.rank(), out = -1;
  co_await t.allreduce_max(&in, &out, 1);
  if (out != t.size() - 1) throw radixk::Error("allreduce wrong");
}
}  // namespace

TEST(ModelEngine, CollectivesComputeTheRightResultsAndTakeAtLeastLogPLatencies) {
  for (const char* name : {"intrepid", "lens"}) {
    for (const int p : {2, 8, 13, 64}) {
      Machine m(name, 64);
      rm::ModelWorld w(m.topo, p, exact());
      auto tasks = spawn(w, collectives);
      ASSERT_NO_THROW(w.run(tasks)) << name << " p=" << p;
      EXPECT_EQ(w.stats().collectives, 5u);
      EXPECT_EQ(w.stats().flows, 0u);
      using Op = Transport::Op;
      std::vector<double> counts(static_cast<std::size_t>(p));
      const double expected = 1e-6 * (p - 1) + w.collective_cost(Op::allreduce_max, 16) +
                              w.collective_cost(Op::allreduce_sum, 24) + w.collective_cost(Op::allgather, 4) +
                              w.collective_cost(Op::barrier, 0);
      const double t = w.transport(0).now();
      for (int r = 0; r < p; ++r) EXPECT_EQ(w.transport(r).now(), t) << r;  // all leave together
      EXPECT_GT(t, expected) << name << " p=" << p;  // + the allgatherv
      // Recursive doubling: at least log2(p) rounds of one message each, none cheaper than the
      // shortest route between two distinct ranks.
      double min_latency = 1e9;
      for (int a = 0; a < p; ++a)
        for (int b = 0; b < p; ++b)
          if (a != b) min_latency = std::min(min_latency, m.topo.route(a, b).latency);
      EXPECT_GE(w.collective_cost(Op::allreduce_max, 8), std::floor(std::log2(p)) * min_latency) << name << " p=" << p;
      EXPECT_GT(w.collective_cost(Op::barrier, 0), 0);
      EXPECT_GE(w.collective_cost(Op::allreduce_max, 1 << 20), w.collective_cost(Op::allreduce_max, 8));
    }
  }
}

TEST(ModelEngine, AllreduceRoundsAreTimedByTheNetworkModel) {
  // Recursive doubling on 4 ranks: two rounds of pairwise exchanges (0-1, 2-3, then 0-2, 1-3),
  // each timed as concurrent flows (8 bytes each).
  Machine m("lens", 64);
  rm::ModelWorld w(m.topo, 4, exact());
  const auto round = [&](std::vector<std::pair<int, int>> pairs) {
    std::vector<rm::NetMessage> msgs;
    for (const auto& [a, b] : pairs) {
      msgs.push_back({a, b, 8, 0, 0});
      msgs.push_back({b, a, 8, 0, 0});
    }
    double t = 0;
    for (const double x : rm::arrival_times(m.topo, msgs, exact_net())) t = std::max(t, x);
    return t;
  };
  EXPECT_DOUBLE_EQ(w.collective_cost(Transport::Op::allreduce_max, 8), round({{0, 1}, {2, 3}}) + round({{0, 2}, {1, 3}}));
  rm::ModelWorld two(m.topo, 2, exact());
  EXPECT_DOUBLE_EQ(two.collective_cost(Transport::Op::allreduce_sum, 8), round({{0, 1}}));
}

TEST(ModelEngine, CollectivesAtScaleSampleRounds) {
  // 1,024 ranks (intrepid's 256 nodes; no message in the network): the round costs come from
  // a sample of 256 ranks per round, not from every pair.
  Machine m("intrepid", 1024);
  rm::EngineOptions sampled;
  sampled.collective_exact_messages = 64;  // rounds of 1,024 messages: sampled, no contention
  rm::ModelWorld w(m.topo, 1024, sampled);
  auto tasks = spawn(w, one_allreduce);
  w.run(tasks);
  const double c = w.collective_cost(Transport::Op::allreduce_max, 8);
  EXPECT_DOUBLE_EQ(w.transport(1023).now(), c);
  EXPECT_GE(c, 10 * m.topo.route(0, 1).latency);
  // Without contention and over a sample: no more than the rounds timed by the network model.
  rm::ModelWorld full(m.topo, 1024);
  const double exact_cost = full.collective_cost(Transport::Op::allreduce_max, 8);
  EXPECT_LE(c, exact_cost * (1 + 1e-12));
  EXPECT_GT(c, 0.5 * exact_cost);
  EXPECT_EQ(w.stats().resumes, 2u * 1024);
  EXPECT_EQ(w.stats().collectives, 1u);
}

TEST(ModelEngine, PerRankStateIsSmall) {
  // The world keeps one transport per rank (and per live request one entry): 1M ranks must fit.
  EXPECT_LE(sizeof(Transport), 48u);
  EXPECT_LE(sizeof(Transport::Request), 4u);
}
