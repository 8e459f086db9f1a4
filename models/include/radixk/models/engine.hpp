// radixk::models model engine: the world of issue 13's fast engine. Every rank of a modeled
// machine runs in one process as a coroutine (radixk::Task) against a ModelTransport (the
// transport concept of radixk/transport.hpp); a wait suspends the rank until the network model
// (netmodel.hpp: NetSim, SMPI's CM02 max-min flows over the machine's real routes) says its
// messages arrived; collectives are charged from a round model of the algorithms SMPI runs.
//
//   rm::NetTopology topo(machine, alloc);
//   rm::ModelWorld world(topo, p);
//   std::vector<radixk::Task<void>> tasks;
//   for (int r = 0; r < p; ++r) tasks.push_back(program(world.transport(r)));
//   world.run(tasks);                    // rethrows what a rank threw; throws on deadlock
//   double t = world.transport(0).now();
//
// Time: each rank has a clock. charge(s) adds s. A send and a receive that match (MPI's rules:
// per (source, destination, tag) in posting order, no wildcards) become one NetSim flow of n
// bytes starting at max(send post, receive post) (SMPI with send-is-detached-thresh:0 is
// rendezvous); both requests complete at the flow's arrival. A wait that is already satisfied
// leaves the clock as it is; otherwise the rank suspends and resumes with clock = max(clock,
// completion). A collective completes at max(arrivals) + its modelled cost (engine.cpp and
// docs/netmodel.md, "The model engine's world", say what that cost ignores).
//
// Deterministic: ranks start in rank order; after each NetSim step the ranks whose waits were
// satisfied resume in rank order; a collective resumes its ranks in rank order. No global state.
#pragma once

#include <coroutine>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <unordered_map>
#include <vector>

#include "radixk/config.hpp"
#include "radixk/models/flat_map.hpp"
#include "radixk/models/netmodel.hpp"
#include "radixk/task.hpp"
#include "radixk/transport.hpp"

namespace radixk::models {

struct EngineOptions {
  NetModelOptions net;  ///< the network model's options (resolve fraction, precision, ...)
  /// Collective cost (engine.cpp): a round of at most this many messages is timed by a NetSim of
  /// its own (contention among them modelled); a larger one by its slowest message alone.
  std::size_t collective_exact_messages = 4096;
  /// ... looked for among this many of its messages spread evenly (first and last included).
  /// Also: allgatherv's ring times every round when p <= this, else p - 1 of the largest block.
  int collective_samples = 256;
  /// allgatherv_shared hands every rank one Gathered (so the compositor derives from the gathered
  /// boxes once for all ranks); false: the compositor gathers into a copy a rank, as under MPI
  /// (the same results, p times the memory and the partition work; for tests).
  bool share_gathers = true;
};

struct EngineStats {
  std::size_t flows = 0;        ///< point-to-point messages posted to the network model
  std::size_t resumes = 0;      ///< coroutine resumptions (the first start of each rank included)
  std::size_t collectives = 0;  ///< collectives completed (each counted once, not per rank)
  std::size_t max_requests = 0; ///< most requests alive at once (memory)
  NetModelStats net;            ///< the network model's counters
};

class ModelWorld;

/// One rank's transport (and its state in the world: keep it small, the world holds one per rank).
class ModelTransport {
 public:
  struct Request {
    std::uint32_t id = kNone;
    friend bool operator==(Request a, Request b) { return a.id == b.id; }
    friend bool operator!=(Request a, Request b) { return a.id != b.id; }
  };
  struct Status {
    int source = -1;
    int tag = -1;
    std::size_t bytes = 0;
  };
  static constexpr int undefined = -32766;  // MPI_UNDEFINED's value in Open MPI and SMPI
  static Request null_request() { return {}; }

  class Awaiter;

  int size() const;
  int rank() const { return rank_; }
  double now() const { return clock_; }
  /// Adds `seconds` (> 0) to this rank's clock; cfg.charge is not called (nothing to simulate).
  void charge(double seconds, const ComposeConfig&) {
    if (seconds > 0) clock_ += seconds;
  }
  void charge(double seconds) {
    if (seconds > 0) clock_ += seconds;
  }

  void irecv(void* buf, std::size_t cap, int src, int tag, Request* req, Bytes bytes = Bytes::real);
  void isend(const void* buf, std::size_t n, int dst, int tag, Request* req, Bytes bytes = Bytes::real);
  std::size_t count(const Status& st) const { return st.bytes; }

  Awaiter wait_any(int n, Request* reqs, int* idx, Status* st, int sleep_us = 0);
  Awaiter wait_all(int n, Request* reqs, int sleep_us = 0);
  Awaiter wait(Request* req, Status* st);
  Awaiter send(const void* buf, std::size_t n, int dst, int tag);
  Awaiter recv(void* buf, std::size_t cap, int src, int tag);
  Awaiter allreduce_max(const long long* in, long long* out, int n);
  Awaiter allreduce_sum(const double* in, double* out, int n);
  Awaiter allgather(const int* in, int* out);
  Awaiter allgatherv(const std::int64_t* in, int n, std::int64_t* out, const int* counts, const int* displs);
  /// allgatherv whose result is one Gathered object every rank's *out points to (transport.hpp),
  /// timed as allgatherv; counts and displs as there (copied into the result).
  Awaiter allgatherv_shared(const std::int64_t* in, int n, const int* counts, const int* displs,
                            std::shared_ptr<const Gathered>* out);
  bool shares_gathers() const;
  Awaiter barrier();

  enum class Op : std::uint8_t {
    wait_any, wait_all, wait, allreduce_max, allreduce_sum, allgather, allgatherv, allgatherv_shared, barrier
  };

  /// What co_await gets. Lives in the coroutine frame while the rank is suspended.
  class Awaiter {
   public:
    Awaiter(const Awaiter&) = delete;
    Awaiter& operator=(const Awaiter&) = delete;
    /// Movable before it is awaited (e.g. returned through a helper), never while suspended.
    Awaiter(Awaiter&& o) noexcept
        : t_(o.t_), op_(o.op_), n_(o.n_), reqs_(o.reqs_ == &o.own_ ? &own_ : o.reqs_), idx_(o.idx_), st_(o.st_),
          own_(o.own_), in_(o.in_), out_(o.out_), counts_(o.counts_), displs_(o.displs_) {}
    Awaiter& operator=(Awaiter&&) = delete;
    bool await_ready();
    void await_suspend(std::coroutine_handle<> h);
    void await_resume();

   private:
    friend class ModelTransport;
    friend class ModelWorld;
    struct Args {
      int n = 0;
      Request* reqs = nullptr;
      int* idx = nullptr;
      Status* st = nullptr;
      const void* in = nullptr;
      void* out = nullptr;
      const int* counts = nullptr;
      const int* displs = nullptr;
    };
    struct SendTag {};
    struct RecvTag {};
    Awaiter(ModelTransport* t, Op op, const Args& a)
        : t_(t), op_(op), n_(a.n), reqs_(a.reqs), idx_(a.idx), st_(a.st), in_(a.in), out_(a.out),
          counts_(a.counts), displs_(a.displs) {}
    // A blocking send / receive: posts into own_ (a move re-points reqs_ at the new own_).
    Awaiter(ModelTransport* t, SendTag, const void* buf, std::size_t n, int dst, int tag);
    Awaiter(ModelTransport* t, RecvTag, void* buf, std::size_t cap, int src, int tag);
    bool satisfied() const;  // the wait could return now
    ModelTransport* t_;
    Op op_;
    int n_ = 0;
    Request* reqs_ = nullptr;
    int* idx_ = nullptr;
    Status* st_ = nullptr;
    Request own_{};  // blocking send / recv
    // collectives
    const void* in_ = nullptr;
    void* out_ = nullptr;
    const int* counts_ = nullptr;
    const int* displs_ = nullptr;
    std::uint32_t pending_ = 0;  // wait_all: waited requests not yet complete
    bool fired_ = false;         // wait_any: a waited request completed
    std::coroutine_handle<> handle_{};
  };

 private:
  friend class ModelWorld;
  static constexpr std::uint32_t kNone = 0xffffffffu;
  ModelTransport(ModelWorld* w, int rank) : world_(w), rank_(rank) {}
  /// irecv and isend after their checks: one request, posted for matching.
  void post_request(void* buf, std::size_t n, int peer, int tag, Request* req, Bytes bytes, bool is_send);
  ModelWorld* world_;
  int rank_;
  bool queued_ = false;  // on the world's ready queue
  double clock_ = 0;
  Awaiter* waiting_ = nullptr;  // suspended in this awaiter
};

class ModelWorld {
 public:
  /// p ranks on the topology's allocation (p <= its ranks).
  ModelWorld(NetTopology& topology, int p, EngineOptions options = {});
  ModelWorld(const ModelWorld&) = delete;
  ModelWorld& operator=(const ModelWorld&) = delete;

  int size() const { return p_; }
  ModelTransport& transport(int rank);
  /// Runs tasks[r] (rank r's program, on transport(r)) for every rank until all are done.
  /// Throws radixk::Error on deadlock (naming waiting ranks) and rethrows, nested in a
  /// radixk::Error naming the rank, what a task threw. Call once per world.
  void run(std::vector<Task<void>>& tasks);
  const EngineStats& stats();
  /// The modelled time of one collective alone (all ranks arriving together), for tests and docs.
  double collective_cost(ModelTransport::Op op, std::size_t bytes_per_rank);

 private:
  friend class ModelTransport;
  using Request = ModelTransport::Request;
  using Awaiter = ModelTransport::Awaiter;
  enum class Kind : std::uint8_t { send, recv };
  struct Req {
    void* buf = nullptr;
    std::size_t n = 0;  // send: bytes; receive: capacity, then the bytes received
    double posted = 0;
    double done = -1;  // completion time once complete
    std::int32_t owner = 0, peer = 0, tag = 0;
    std::uint32_t next = ModelTransport::kNone;     // channel FIFO / free list
    std::uint32_t partner = ModelTransport::kNone;  // the matched request, once matched
    Kind kind = Kind::send;
    Bytes bytes = Bytes::real;
    bool waited = false;  // its owner is suspended waiting for it
  };
  struct ChanKey {
    std::int32_t dst, src, tag;
    bool operator==(const ChanKey& o) const { return dst == o.dst && src == o.src && tag == o.tag; }
  };
  struct ChanHash {
    std::size_t operator()(const ChanKey& k) const noexcept;
  };
  struct Chan {
    std::uint32_t head = ModelTransport::kNone, tail = ModelTransport::kNone;
    bool sends = false;  // the queue holds unmatched sends (else receives)
  };
  struct Hop {
    double latency = 0, bandwidth = -1;
  };

  std::uint32_t alloc_req();
  void free_req(std::uint32_t id);
  Req& req(Request r);
  void post(std::uint32_t id, ChanKey key, bool is_send);
  void match(std::uint32_t send, std::uint32_t recv);
  void complete(std::uint32_t id, double time);
  void arrive(Awaiter& a);  // a rank enters a collective
  void finish_collective();
  void enqueue(ModelTransport& t);
  std::string describe_wait(const ModelTransport& t);
  // collective cost model (engine.cpp)
  double message_cost(int src, int dst, double bytes);
  double round_time(const std::vector<NetMessage>& round);
  double cost_allreduce(double bytes);
  double cost_allgather(double block);
  double cost_allgatherv(const std::vector<double>& block);
  double cost_barrier();
  double cost_bcast(double bytes, int root);

  NetTopology& topo_;
  int p_;
  EngineOptions opt_;
  NetSim sim_;
  std::deque<ModelTransport> ranks_;  // stable addresses
  ChunkedVector<Req> reqs_;  // the requests pool (chunks: no copy as it grows)
  std::uint32_t free_ = ModelTransport::kNone;
  std::size_t live_reqs_ = 0;
  FlatMap<ChanKey, Chan, ChanHash> chans_;  // unmatched requests per channel
  std::vector<std::uint32_t> flow_send_;  // flow id -> its send request
  std::deque<ModelTransport*> ready_;
  std::vector<int> touched_;  // ranks whose waits a step satisfied
  // the collective being entered
  ModelTransport::Op coll_op_{};
  int coll_n_ = 0, coll_arrived_ = 0;
  double coll_time_ = 0;
  std::unordered_map<std::uint64_t, Hop> hops_;       // route figures of sampled pairs
  std::unordered_map<std::uint64_t, double> costs_;  // (op, bytes) -> collective cost
  EngineStats stats_;
  bool ran_ = false;
};

}  // namespace radixk::models
