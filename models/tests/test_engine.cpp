// The model engine's world (engine.hpp): small coroutine programs on built-in machines. Message
// times are checked against the network model's batch interface (arrival_times) for the same
// messages; clocks, bytes, matching order, errors, collectives and determinism directly.
#include "radixk/models/engine.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numeric>
#include <string>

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
    co_await t.recv(buf.data(), buf.size(), 0, 5);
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

TEST(ModelEngine, CollectivesAtScaleSampleRounds) {
  // 1,024 ranks (intrepid's 256 nodes; no message in the network): the round costs come from
  // a sample of 256 ranks per round, not from every pair.
  Machine m("intrepid", 1024);
  rm::ModelWorld w(m.topo, 1024);
  auto tasks = spawn(w, one_allreduce);
  w.run(tasks);
  const double c = w.collective_cost(Transport::Op::allreduce_max, 8);
  EXPECT_DOUBLE_EQ(w.transport(1023).now(), c);
  EXPECT_GE(c, 10 * m.topo.route(0, 1).latency);
  EXPECT_EQ(w.stats().resumes, 2u * 1024);
  EXPECT_EQ(w.stats().collectives, 1u);
}

TEST(ModelEngine, PerRankStateIsSmall) {
  // The world keeps one transport per rank (and per live request one entry): 1M ranks must fit.
  EXPECT_LE(sizeof(Transport), 48u);
  EXPECT_LE(sizeof(Transport::Request), 4u);
}
