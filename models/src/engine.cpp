// The model engine's world and transport (engine.hpp; docs/netmodel.md, "The model engine's world").
#include "radixk/models/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>

#include "radixk/types.hpp"

namespace radixk::models {

namespace {
constexpr std::uint32_t kNone = 0xffffffffu;

const char* op_name(ModelTransport::Op op) {
  switch (op) {
    case ModelTransport::Op::wait_any: return "wait_any";
    case ModelTransport::Op::wait_all: return "wait_all";
    case ModelTransport::Op::wait: return "wait";
    case ModelTransport::Op::allreduce_max: return "allreduce_max";
    case ModelTransport::Op::allreduce_sum: return "allreduce_sum";
    case ModelTransport::Op::allgather: return "allgather";
    case ModelTransport::Op::allgatherv: return "allgatherv";
    case ModelTransport::Op::allgatherv_shared: return "allgatherv (shared)";
    case ModelTransport::Op::barrier: return "barrier";
  }
  return "?";
}

bool is_collective(ModelTransport::Op op) {
  return op != ModelTransport::Op::wait_any && op != ModelTransport::Op::wait_all && op != ModelTransport::Op::wait;
}
}  // namespace

// ---- transport ----------------------------------------------------------------------------------

int ModelTransport::size() const { return world_->p_; }

void ModelTransport::irecv(void* buf, std::size_t cap, int src, int tag, Request* req, Bytes bytes) {
  if (src < 0 || src >= world_->p_)
    throw Error("model engine: rank " + std::to_string(rank_) + " posts a receive from rank " + std::to_string(src) +
                ", outside the " + std::to_string(world_->p_) + " ranks (wildcards are not supported)");
  if (tag < 0)
    throw Error("model engine: rank " + std::to_string(rank_) + " posts a receive with tag " + std::to_string(tag) +
                " (tags must be >= 0; wildcards are not supported)");
  post_request(buf, cap, src, tag, req, bytes, false);
}

void ModelTransport::isend(const void* buf, std::size_t n, int dst, int tag, Request* req, Bytes bytes) {
  if (dst < 0 || dst >= world_->p_)
    throw Error("model engine: rank " + std::to_string(rank_) + " sends to rank " + std::to_string(dst) +
                ", outside the " + std::to_string(world_->p_) + " ranks");
  if (tag < 0)
    throw Error("model engine: rank " + std::to_string(rank_) + " sends with tag " + std::to_string(tag) +
                " (tags must be >= 0)");
  post_request(const_cast<void*>(buf), n, dst, tag, req, bytes, true);
}

void ModelTransport::post_request(void* buf, std::size_t n, int peer, int tag, Request* req, Bytes bytes,
                                  bool is_send) {
  auto& w = *world_;
  const std::uint32_t id = w.alloc_req();
  ModelWorld::Req& r = w.reqs_[id];
  r.buf = buf;
  r.n = n;
  r.posted = clock_;
  r.owner = rank_;
  r.peer = peer;
  r.tag = tag;
  r.kind = is_send ? ModelWorld::Kind::send : ModelWorld::Kind::recv;
  r.bytes = bytes;
  req->id = id;
  // Channels are keyed (receiver, sender, tag).
  w.post(id, is_send ? ModelWorld::ChanKey{peer, rank_, tag} : ModelWorld::ChanKey{rank_, peer, tag}, is_send);
}

using Awaiter = ModelTransport::Awaiter;

Awaiter ModelTransport::wait_any(int n, Request* reqs, int* idx, Status* st, int) {
  return Awaiter(this, Op::wait_any, {.n = n, .reqs = reqs, .idx = idx, .st = st});
}
Awaiter ModelTransport::wait_all(int n, Request* reqs, int) { return Awaiter(this, Op::wait_all, {.n = n, .reqs = reqs}); }
Awaiter ModelTransport::wait(Request* req, Status* st) { return Awaiter(this, Op::wait, {.n = 1, .reqs = req, .st = st}); }
Awaiter ModelTransport::send(const void* buf, std::size_t n, int dst, int tag) {
  return Awaiter(this, Awaiter::SendTag{}, buf, n, dst, tag);
}
Awaiter ModelTransport::recv(void* buf, std::size_t cap, int src, int tag) {
  return Awaiter(this, Awaiter::RecvTag{}, buf, cap, src, tag);
}
Awaiter::Awaiter(ModelTransport* t, SendTag, const void* buf, std::size_t n, int dst, int tag)
    : t_(t), op_(Op::wait), n_(1), reqs_(&own_) {
  t->isend(buf, n, dst, tag, &own_, Bytes::real);
}
Awaiter::Awaiter(ModelTransport* t, RecvTag, void* buf, std::size_t cap, int src, int tag)
    : t_(t), op_(Op::wait), n_(1), reqs_(&own_) {
  t->irecv(buf, cap, src, tag, &own_, Bytes::real);
}
Awaiter ModelTransport::allreduce_max(const long long* in, long long* out, int n) {
  return Awaiter(this, Op::allreduce_max, {.n = n, .in = in, .out = out});
}
Awaiter ModelTransport::allreduce_sum(const double* in, double* out, int n) {
  return Awaiter(this, Op::allreduce_sum, {.n = n, .in = in, .out = out});
}
Awaiter ModelTransport::allgather(const int* in, int* out) {
  return Awaiter(this, Op::allgather, {.n = 1, .in = in, .out = out});
}
Awaiter ModelTransport::allgatherv(const std::int64_t* in, int n, std::int64_t* out, const int* counts,
                                   const int* displs) {
  return Awaiter(this, Op::allgatherv, {.n = n, .in = in, .out = out, .counts = counts, .displs = displs});
}
Awaiter ModelTransport::allgatherv_shared(const std::int64_t* in, int n, const int* counts, const int* displs,
                                          std::shared_ptr<const Gathered>* out) {
  return Awaiter(this, Op::allgatherv_shared, {.n = n, .in = in, .out = out, .counts = counts, .displs = displs});
}
bool ModelTransport::shares_gathers() const { return world_->opt_.share_gathers; }
Awaiter ModelTransport::barrier() { return Awaiter(this, Op::barrier, {}); }

bool ModelTransport::Awaiter::satisfied() const {
  const auto& reqs = t_->world_->reqs_;
  bool any_active = false;
  for (int i = 0; i < n_; ++i) {
    const Request r = reqs_[i];
    if (r.id == kNone) continue;
    any_active = true;
    const bool done = reqs[r.id].done >= 0;
    if (op_ == Op::wait_any && done) return true;
    if (op_ != Op::wait_any && !done) return false;
  }
  return op_ != Op::wait_any || !any_active;
}

bool ModelTransport::Awaiter::await_ready() {
  if (is_collective(op_)) return false;
  return satisfied();
}

void ModelTransport::Awaiter::await_suspend(std::coroutine_handle<> h) {
  handle_ = h;
  t_->waiting_ = this;
  auto& w = *t_->world_;
  if (is_collective(op_)) {
    try {
      w.arrive(*this);
    } catch (...) {
      t_->waiting_ = nullptr;
      throw;  // resumes the coroutine with the exception
    }
    return;
  }
  pending_ = 0;
  fired_ = false;
  for (int i = 0; i < n_; ++i) {
    const Request r = reqs_[i];
    if (r.id == kNone) continue;
    auto& q = w.reqs_[r.id];
    if (q.done < 0) {
      q.waited = true;
      ++pending_;
    }
  }
}

void ModelTransport::Awaiter::await_resume() {
  t_->waiting_ = nullptr;
  if (is_collective(op_)) return;  // the world set the clock and the results
  auto& w = *t_->world_;
  if (op_ == Op::wait_any) {
    int best = -1;
    double best_t = 0;
    for (int i = 0; i < n_; ++i) {
      const Request r = reqs_[i];
      if (r.id == kNone) continue;
      auto& q = w.reqs_[r.id];
      q.waited = false;
      if (q.done >= 0 && (best < 0 || q.done < best_t)) {
        best = i;
        best_t = q.done;
      }
    }
    if (best < 0) {
      if (idx_) *idx_ = undefined;
      return;
    }
    const auto& q = w.reqs_[reqs_[best].id];
    t_->clock_ = std::max(t_->clock_, q.done);
    if (st_) *st_ = {q.peer, q.tag, q.n};
    if (idx_) *idx_ = best;
    w.free_req(reqs_[best].id);
    reqs_[best] = null_request();
    return;
  }
  // wait_all / wait: every active request is complete
  for (int i = 0; i < n_; ++i) {
    const Request r = reqs_[i];
    if (r.id == kNone) continue;
    const auto& q = w.reqs_[r.id];
    t_->clock_ = std::max(t_->clock_, q.done);
    if (st_ && op_ == Op::wait) *st_ = {q.peer, q.tag, q.n};
    w.free_req(r.id);
    reqs_[i] = null_request();
  }
}

// ---- world --------------------------------------------------------------------------------------

std::size_t ModelWorld::ChanHash::operator()(const ChanKey& k) const noexcept {
  std::uint64_t h = static_cast<std::uint32_t>(k.dst);
  h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.src);
  h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.tag);
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  return static_cast<std::size_t>(h ^ (h >> 32));  // FlatMap takes the low bits
}

ModelWorld::ModelWorld(NetTopology& topology, int p, EngineOptions options)
    : topo_(topology), p_(p), opt_(options), sim_(topology, options.net) {
  if (p < 1 || p > topology.allocation().procs)
    throw Error("model engine: " + std::to_string(p) + " ranks, but the allocation has " +
                std::to_string(topology.allocation().procs) + " (allocate the machine for at least p ranks)");
  if (opt_.collective_samples < 2)
    throw Error("model engine: collective_samples must be at least 2, got " + std::to_string(opt_.collective_samples));
  for (int r = 0; r < p; ++r) ranks_.push_back(ModelTransport(this, r));
}

ModelTransport& ModelWorld::transport(int rank) {
  if (rank < 0 || rank >= p_)
    throw Error("model engine: no rank " + std::to_string(rank) + " (the world has " + std::to_string(p_) + ")");
  return ranks_[static_cast<std::size_t>(rank)];
}

const EngineStats& ModelWorld::stats() {
  stats_.net = sim_.stats();
  return stats_;
}

std::uint32_t ModelWorld::alloc_req() {
  std::uint32_t id;
  if (free_ != kNone) {
    id = free_;
    free_ = reqs_[id].next;
    reqs_[id] = Req{};
  } else {
    if (reqs_.size() >= kNone) throw Error("model engine: more than 2^32 - 1 requests alive");
    id = static_cast<std::uint32_t>(reqs_.size());
    reqs_.emplace_back();
  }
  ++live_reqs_;
  stats_.max_requests = std::max(stats_.max_requests, live_reqs_);
  return id;
}

void ModelWorld::free_req(std::uint32_t id) {
  reqs_[id].next = free_;
  reqs_[id].done = -2;
  free_ = id;
  --live_reqs_;
}

void ModelWorld::post(std::uint32_t id, ChanKey key, bool is_send) {
  Chan* c = chans_.find(key);
  if (c && c->sends != is_send) {  // the oldest unmatched partner
    const std::uint32_t other = c->head;
    c->head = reqs_[other].next;
    reqs_[other].next = kNone;
    if (c->head == kNone) chans_.erase(c);
    if (is_send)
      match(id, other);
    else
      match(other, id);
    return;
  }
  if (!c) {
    chans_.try_emplace(key, Chan{id, id, is_send});
    return;
  }
  reqs_[c->tail].next = id;
  c->tail = id;
}

void ModelWorld::match(std::uint32_t s, std::uint32_t r) {
  Req& S = reqs_[s];
  Req& R = reqs_[r];
  if (S.bytes != R.bytes)
    throw Error("model engine: rank " + std::to_string(S.owner) + " sends to rank " + std::to_string(R.owner) +
                " with tag " + std::to_string(S.tag) + (S.bytes == Bytes::real ? " real" : " modeled") +
                " bytes, but the receive expects " + (R.bytes == Bytes::real ? "real" : "modeled") +
                " bytes (pass the same Bytes on both sides)");
  if (S.bytes == Bytes::real) {
    if (S.n > R.n)
      throw Error("model engine: message truncated (MPI_ERR_TRUNCATE): rank " + std::to_string(S.owner) + " sends " +
                  std::to_string(S.n) + " bytes to rank " + std::to_string(R.owner) + " with tag " +
                  std::to_string(S.tag) + ", whose receive has room for " + std::to_string(R.n));
    if (S.n > 0) std::memcpy(R.buf, S.buf, S.n);
  }
  R.n = S.n;  // what the receive's status reports (modeled: the true size, nothing copied)
  S.partner = r;
  R.partner = s;
  const double start = std::max(S.posted, R.posted);
  const std::size_t flow = sim_.post(S.owner, R.owner, static_cast<double>(S.n), start);
  if (flow != flow_send_.size()) throw std::logic_error("model engine: network flow ids out of step");
  flow_send_.push_back(s);
  ++stats_.flows;
}

void ModelWorld::complete(std::uint32_t id, double time) {
  Req& q = reqs_[id];
  q.done = time;
  if (!q.waited) return;
  q.waited = false;
  ModelTransport& t = ranks_[static_cast<std::size_t>(q.owner)];
  Awaiter* a = t.waiting_;
  if (!a) return;
  if (a->op_ == ModelTransport::Op::wait_any)
    a->fired_ = true;
  else if (a->pending_ > 0)
    --a->pending_;
  if ((a->fired_ || a->pending_ == 0) && !t.queued_) {
    t.queued_ = true;
    touched_.push_back(t.rank_);
  }
}

void ModelWorld::enqueue(ModelTransport& t) {
  t.queued_ = true;
  ready_.push_back(&t);
}

void ModelWorld::arrive(Awaiter& a) {
  ModelTransport& t = *a.t_;
  if (coll_arrived_ == 0) {
    coll_op_ = a.op_;
    coll_n_ = a.n_;
    coll_time_ = t.clock_;
  } else if (a.op_ != coll_op_ || (a.op_ != ModelTransport::Op::allgatherv &&
                                    a.op_ != ModelTransport::Op::allgatherv_shared && a.n_ != coll_n_)) {
    throw Error("model engine: rank " + std::to_string(t.rank_) + " enters " + op_name(a.op_) + " of " +
                std::to_string(a.n_) + " elements while " + std::to_string(coll_arrived_) + " ranks are in " +
                op_name(coll_op_) + " of " + std::to_string(coll_n_) +
                " (every rank must call the same collectives in the same order)");
  }
  if (a.n_ < 0) throw Error("model engine: rank " + std::to_string(t.rank_) + " passes a negative count to a collective");
  coll_time_ = std::max(coll_time_, t.clock_);
  if (++coll_arrived_ == p_) finish_collective();
}

void ModelWorld::finish_collective() {
  using Op = ModelTransport::Op;
  const auto aw = [&](int r) -> Awaiter& { return *ranks_[static_cast<std::size_t>(r)].waiting_; };
  const auto n = static_cast<std::size_t>(coll_n_);
  double cost = 0;
  switch (coll_op_) {
    case Op::allreduce_max: {
      std::vector<long long> acc(static_cast<const long long*>(aw(0).in_), static_cast<const long long*>(aw(0).in_) + n);
      for (int r = 1; r < p_; ++r) {
        const auto* in = static_cast<const long long*>(aw(r).in_);
        for (std::size_t i = 0; i < n; ++i) acc[i] = std::max(acc[i], in[i]);
      }
      for (int r = 0; r < p_; ++r)
        if (n) std::memcpy(aw(r).out_, acc.data(), n * sizeof(long long));
      cost = collective_cost(coll_op_, n * sizeof(long long));
      break;
    }
    case Op::allreduce_sum: {
      // Summed in rank order (SMPI's recursive doubling adds in another order: the last bits may differ).
      std::vector<double> acc(n, 0.0);
      for (int r = 0; r < p_; ++r) {
        const auto* in = static_cast<const double*>(aw(r).in_);
        for (std::size_t i = 0; i < n; ++i) acc[i] += in[i];
      }
      for (int r = 0; r < p_; ++r)
        if (n) std::memcpy(aw(r).out_, acc.data(), n * sizeof(double));
      cost = collective_cost(coll_op_, n * sizeof(double));
      break;
    }
    case Op::allgather: {
      std::vector<int> all(static_cast<std::size_t>(p_));
      for (int r = 0; r < p_; ++r) all[static_cast<std::size_t>(r)] = *static_cast<const int*>(aw(r).in_);
      for (int r = 0; r < p_; ++r) std::memcpy(aw(r).out_, all.data(), all.size() * sizeof(int));
      cost = collective_cost(coll_op_, sizeof(int));
      break;
    }
    case Op::allgatherv:
    case Op::allgatherv_shared: {
      // Every rank must pass the same counts and displacements (rank 0's are used).
      const int* counts = aw(0).counts_;
      const int* displs = aw(0).displs_;
      std::size_t extent = 0;
      std::vector<double> block(static_cast<std::size_t>(p_));
      for (int r = 0; r < p_; ++r) {
        if (aw(r).n_ != counts[r] || counts[r] < 0 || displs[r] < 0)
          throw Error("model engine: allgatherv: rank " + std::to_string(r) + " sends " + std::to_string(aw(r).n_) +
                      " elements but counts[" + std::to_string(r) + "] is " + std::to_string(counts[r]) +
                      " (displacement " + std::to_string(displs[r]) + ")");
        extent = std::max(extent, static_cast<std::size_t>(displs[r]) + static_cast<std::size_t>(counts[r]));
        block[static_cast<std::size_t>(r)] = static_cast<double>(counts[r]) * sizeof(std::int64_t);
      }
      std::vector<std::int64_t> all(extent, 0);
      for (int r = 0; r < p_; ++r)
        if (counts[r])
          std::memcpy(all.data() + displs[r], aw(r).in_, static_cast<std::size_t>(counts[r]) * sizeof(std::int64_t));
      cost = cost_allgatherv(block);
      if (coll_op_ == Op::allgatherv_shared) {  // one result for every rank
        auto g = std::make_shared<Gathered>();
        g->data = std::move(all);
        g->counts.assign(counts, counts + p_);
        g->displs.assign(displs, displs + p_);
        g->shared = true;
        const std::shared_ptr<const Gathered> shared = std::move(g);
        for (int r = 0; r < p_; ++r) *static_cast<std::shared_ptr<const Gathered>*>(aw(r).out_) = shared;
        break;
      }
      for (int r = 0; r < p_; ++r)
        if (extent) std::memcpy(aw(r).out_, all.data(), extent * sizeof(std::int64_t));
      break;
    }
    case Op::barrier: cost = collective_cost(coll_op_, 0); break;
    default: throw std::logic_error("model engine: not a collective");
  }
  const double done = coll_time_ + cost;
  for (int r = 0; r < p_; ++r) {
    ModelTransport& t = ranks_[static_cast<std::size_t>(r)];
    t.clock_ = done;
    enqueue(t);
  }
  coll_arrived_ = 0;
  ++stats_.collectives;
}

std::string ModelWorld::describe_wait(const ModelTransport& t) {
  std::string s = "rank " + std::to_string(t.rank_);
  const Awaiter* a = t.waiting_;
  if (!a) return s + " is suspended outside the transport";
  if (is_collective(a->op_))
    return s + " is in " + op_name(a->op_) + " (" + std::to_string(coll_arrived_) + " of " + std::to_string(p_) +
           " ranks arrived)";
  s += std::string(" waits (") + op_name(a->op_) + ") for";
  int shown = 0;
  for (int i = 0; i < a->n_ && shown < 3; ++i) {
    const Request r = a->reqs_[i];
    if (r.id == kNone) continue;
    const Req& q = reqs_[r.id];
    if (q.done >= 0) continue;
    const bool matched = q.partner != kNone;
    s += std::string(shown ? "," : "") + (q.kind == Kind::send ? " a send to rank " : " a receive from rank ") +
         std::to_string(q.peer) + " tag " + std::to_string(q.tag) + (matched ? " (in flight)" : " (unmatched)");
    ++shown;
  }
  return s;
}

void ModelWorld::run(std::vector<Task<void>>& tasks) {
  if (tasks.size() != static_cast<std::size_t>(p_))
    throw Error("model engine: run needs one task per rank: " + std::to_string(tasks.size()) + " tasks for " +
                std::to_string(p_) + " ranks");
  if (ran_) throw Error("model engine: run was called twice on one world (make a new ModelWorld per run)");
  ran_ = true;
  int finished = 0;
  const auto check = [&](int r) {
    auto& task = tasks[static_cast<std::size_t>(r)];
    if (!task.done()) return;
    ++finished;
    try {
      task.result();
    } catch (const std::exception& e) {
      std::throw_with_nested(Error("model engine: rank " + std::to_string(r) + " failed: " + e.what()));
    } catch (...) {
      std::throw_with_nested(Error("model engine: rank " + std::to_string(r) + " failed (not a std::exception)"));
    }
  };
  for (int r = 0; r < p_; ++r) {
    if (!tasks[static_cast<std::size_t>(r)].valid())
      throw Error("model engine: the task of rank " + std::to_string(r) + " is empty");
  }
  for (int r = 0; r < p_; ++r) {
    tasks[static_cast<std::size_t>(r)].start();
    ++stats_.resumes;
    check(r);
  }
  std::vector<NetSim::Completion> done;
  for (;;) {
    while (!ready_.empty()) {
      ModelTransport* t = ready_.front();
      ready_.pop_front();
      t->queued_ = false;
      Awaiter* a = t->waiting_;
      if (!a) throw std::logic_error("model engine: a ready rank is not waiting");
      ++stats_.resumes;
      a->handle_.resume();
      check(t->rank_);
    }
    if (finished == p_) break;
    if (!sim_.step(done)) {
      std::string msg = "model engine: deadlock: " + std::to_string(p_ - finished) +
                        " ranks wait and no message is in flight: ";
      int shown = 0;
      for (int r = 0; r < p_ && shown < 4; ++r) {
        if (tasks[static_cast<std::size_t>(r)].done()) continue;
        msg += (shown ? "; " : "") + describe_wait(ranks_[static_cast<std::size_t>(r)]);
        ++shown;
      }
      if (p_ - finished > shown) msg += "; ...";
      throw Error(msg);
    }
    for (const auto& c : done) {
      const std::uint32_t s = flow_send_[c.flow];
      const std::uint32_t r = reqs_[s].partner;
      complete(r, c.time);
      complete(s, c.time);
    }
    std::sort(touched_.begin(), touched_.end());
    for (const int r : touched_) ready_.push_back(&ranks_[static_cast<std::size_t>(r)]);
    touched_.clear();
  }
}

// ---- collective cost model ------------------------------------------------------------------------
//
// SMPI runs the project's collectives with smpi/coll-selector:ompi, smpi/allreduce:rdb and
// smpi/bcast:binomial_tree (platforms/src/run_files.cpp, smpi_cfg). The algorithms and the ompi
// decision rules below are read from SimGrid 3.32 (src/smpi/colls/smpi_openmpi_selector.cpp,
// allreduce/allreduce-rdb.cpp, allgather/*, allgatherv/*, barrier/barrier-ompi.cpp,
// bcast/bcast-binomial-tree.cpp). Each algorithm is a sequence of rounds, each a set of
// concurrent messages (a rank's sub-steps in sequence are rounds of their own, SimGrid's
// order); the collective costs the sum of its rounds' times. A round of at most
// `collective_exact_messages` messages is timed by a NetSim of its own (all its messages start
// together; their contention on shared links is modelled); a larger one costs its slowest
// message alone on its route, route latency + (bytes + 16-byte envelope) / the route's slowest
// link (and CM02's TCP-gamma bound), looked for among `collective_samples` of its messages
// spread evenly (first and last included): no contention, a lower bound. What this ignores:
//  - skew: ranks enter at different times and SMPI lets early ones start their rounds (and
//    rounds overlap where a rank is done with one before others are); here the collective
//    starts when the last rank arrives and every round waits for its slowest message;
//  - the point-to-point flows in flight at the same time (a collective does not slow them, nor
//    they it);
//  - above collective_exact_messages per round: contention (see above);
//  - self sendrecvs are free, as in SMPI (Request::sendrecv copies memory when both ends are the
//    caller, and simulate-computation:no charges no copy), as is Datatype::copy.
// Ring-like algorithms (p - 1 rounds; the ompi rules choose them for large blocks) time one
// round and multiply, with the largest block when the blocks differ and p > collective_samples
// (an upper bound); neighbour exchange times its two alternating patterns once each. Costs are
// cached per (operation, bytes) (allgatherv's depend on the counts and are recomputed).

double ModelWorld::message_cost(int src, int dst, double bytes) {
  const std::uint64_t key = static_cast<std::uint64_t>(src) * static_cast<std::uint64_t>(p_) + static_cast<std::uint64_t>(dst);
  auto it = hops_.find(key);
  if (it == hops_.end()) {
    const NetRoute r = topo_.route(src, dst);
    Hop h{r.latency, r.bound};
    if (r.latency > 0 && opt_.net.tcp_gamma > 0) {
      const double gamma = opt_.net.tcp_gamma / (2 * r.latency);
      h.bandwidth = h.bandwidth < 0 ? gamma : std::min(h.bandwidth, gamma);
    }
    it = hops_.emplace(key, h).first;
  }
  const Hop& h = it->second;
  return h.latency + (h.bandwidth > 0 ? (bytes + opt_.net.envelope_bytes) / h.bandwidth : 0.0);
}

double ModelWorld::round_time(const std::vector<NetMessage>& round) {
  if (round.empty()) return 0;
  double t = 0;
  if (round.size() <= opt_.collective_exact_messages) {
    for (const double a : arrival_times(topo_, round, opt_.net)) t = std::max(t, a);
    return t;
  }
  const std::size_t n = round.size(), samples = static_cast<std::size_t>(opt_.collective_samples);
  std::size_t last = n;
  for (std::size_t s = 0; s < samples; ++s) {
    const auto i = static_cast<std::size_t>(static_cast<double>(s) * static_cast<double>(n - 1) / static_cast<double>(samples - 1));
    if (i == last) continue;
    last = i;
    t = std::max(t, message_cost(round[i].src, round[i].dst, round[i].bytes));
  }
  return t;
}

namespace {
int floor_pow2(int p) {
  int k = 1;
  while (k <= p / 2) k <<= 1;
  return k;
}
using Round = std::vector<NetMessage>;
void add(Round& round, int src, int dst, double bytes) { round.push_back({src, dst, bytes, 0, 0}); }
}  // namespace

double ModelWorld::cost_bcast(double bytes, int root) {
  // bcast__binomial_tree (MPICH's): levels mask = the largest power of two below p down to 1;
  // at each, the relative ranks that are multiples of 2 mask (they have the data) send to + mask.
  double t = 0;
  int top = 1;
  while (top < p_) top <<= 1;
  for (int mask = top >> 1; mask >= 1; mask >>= 1) {
    Round r;
    for (int rel = 0; rel + mask < p_; rel += 2 * mask) add(r, (rel + root) % p_, (rel + mask + root) % p_, bytes);
    t += round_time(r);
  }
  return t;
}

double ModelWorld::cost_allreduce(double b) {
  // allreduce__rdb: non-power-of-two: the even ranks below 2 rem hand their data to the next;
  // recursive doubling among pof2 ranks; the odd ranks below 2 rem hand the result back.
  const int pof2 = floor_pow2(p_), rem = p_ - pof2;
  const auto real = [&](int nr) { return nr < rem ? 2 * nr + 1 : nr + rem; };
  double t = 0;
  Round r;
  if (rem > 0) {
    for (int i = 0; i < rem; ++i) add(r, 2 * i, 2 * i + 1, b);
    t += round_time(r);
  }
  for (int mask = 1; mask < pof2; mask <<= 1) {
    r.clear();
    for (int nr = 0; nr < pof2; ++nr) add(r, real(nr), real(nr ^ mask), b);
    t += round_time(r);
  }
  if (rem > 0) {
    r.clear();
    for (int i = 0; i < rem; ++i) add(r, 2 * i + 1, 2 * i, b);
    t += round_time(r);
  }
  return t;
}

namespace {
/// Open MPI's neighbour exchange (even p): pattern A pairs (0,1), (2,3), ...; pattern B pairs
/// (1,2), (3,4), ..., (p-1,0). Round 0 is A with one block each; rounds 1 .. p/2 - 1 alternate B, A
/// with two blocks (`bytes2(r)`: what rank r forwards).
template <class F1, class F2>
Round neighbour_round(int p, bool pattern_a, F1&& bytes1, F2&& bytes2, bool first) {
  Round r;
  for (int i = 0; i < p; ++i) {
    const bool even = i % 2 == 0;
    const int nb = pattern_a ? (even ? i + 1 : i - 1) : (even ? (i - 1 + p) % p : (i + 1) % p);
    add(r, i, nb, first ? bytes1(i) : bytes2(i));
  }
  return r;
}
}  // namespace

double ModelWorld::cost_allgather(double block) {
  const int p = p_;
  const double total = block;  // SimGrid 3.32's allgather__ompi decides on dsize x scount (one rank's block)
  enum { bruck = 2, rdb = 3, ring = 4, neighbor = 5, pair = 6 };
  int alg;
  if (p == 2) alg = pair;
  else if (p < 32) alg = rdb;
  else if (p < 64) alg = total < 1024 ? rdb : total < 65536 ? neighbor : ring;
  else if (p < 128) alg = total < 512 ? rdb : total < 65536 ? neighbor : ring;
  else if (p < 256) alg = total < 512 ? rdb : total < 131072 ? neighbor : total < 524288 ? ring : total < 1048576 ? neighbor : ring;
  else if (p < 512) alg = total < 32 ? rdb : total < 128 ? bruck : total < 1024 ? rdb : total < 131072 ? neighbor : total < 524288 ? ring : total < 1048576 ? neighbor : ring;
  else if (p < 1024) alg = total < 64 ? rdb : total < 256 ? bruck : total < 2048 ? rdb : neighbor;
  else if (p < 2048) alg = total < 4 ? rdb : total < 8 ? bruck : total < 16 ? rdb : total < 32 ? bruck : total < 256 ? rdb : total < 512 ? bruck : total < 4096 ? rdb : neighbor;
  else if (p < 4096) alg = total < 32 ? bruck : total < 128 ? rdb : total < 512 ? bruck : total < 4096 ? rdb : neighbor;
  else alg = total < 2 ? rdb : total < 8 ? bruck : total < 16 ? rdb : total < 512 ? bruck : total < 4096 ? rdb : neighbor;
  if (p == 1) return 0;  // (self sendrecvs are memory copies in SMPI: free)
  if (alg == neighbor && p % 2) alg = ring;  // Open MPI's neighbour exchange needs an even p
  Round r;
  switch (alg) {
    case pair:
      add(r, 0, 1, block);
      add(r, 1, 0, block);
      return round_time(r);
    case rdb: {
      // Round (mask): rank r exchanges its subtree's blocks with r ^ mask (if it exists). In the
      // last group of 2 mask ranks, if incomplete, the lower half then passes the upper half's
      // npc = p - group - mask blocks down a binomial tree (levels mask / 2 .. 1, in sequence).
      double t = 0;
      for (int mask = 1, i = 0; mask < p; mask <<= 1, ++i) {
        r.clear();
        for (int rr = 0; rr < p; ++rr) {
          const int dst = rr ^ mask, root = (rr >> i) << i;
          if (dst < p) add(r, rr, dst, std::min(mask, p - root) * block);
        }
        t += round_time(r);
        const int group = ((p - 1) / (2 * mask)) * (2 * mask);
        const int npc = p - group - mask;
        if (group + 2 * mask <= p || npc <= 0) continue;  // complete, or nothing to pass on
        int k = i;  // SimGrid's k: log2(mask), one less per level
        for (int tmp = mask >> 1; tmp; tmp >>= 1, --k) {
          r.clear();
          for (int rr = group; rr < group + mask; ++rr) {
            const int dst = rr ^ tmp, tree = (rr >> k) << k;
            if (dst > rr && rr < tree + npc && dst >= tree + npc) add(r, rr, dst, npc * block);
          }
          t += round_time(r);
        }
      }
      return t;
    }
    case bruck: {
      double t = 0;
      int pof2 = 1;
      for (; pof2 <= p / 2; pof2 *= 2) {
        r.clear();
        for (int rr = 0; rr < p; ++rr) add(r, rr, (rr - pof2 + p) % p, pof2 * block);
        t += round_time(r);
      }
      if (p - pof2 > 0) {
        r.clear();
        for (int rr = 0; rr < p; ++rr) add(r, rr, (rr - pof2 + p) % p, (p - pof2) * block);
        t += round_time(r);
      }
      return t;  // the final rotation is two self sendrecvs: memory copies
    }
    case ring:
      for (int rr = 0; rr < p; ++rr) add(r, rr, (rr + 1) % p, block);
      return (p - 1) * round_time(r);
    default: {  // neighbour exchange
      const auto one = [&](int) { return block; };
      const auto two = [&](int) { return 2 * block; };
      const int later = p / 2 - 1, b_rounds = (later + 1) / 2, a_rounds = later / 2;
      return round_time(neighbour_round(p, true, one, two, true)) +
             b_rounds * round_time(neighbour_round(p, false, one, two, false)) +
             a_rounds * round_time(neighbour_round(p, true, one, two, false));
    }
  }
}

double ModelWorld::cost_allgatherv(const std::vector<double>& block) {
  const int p = p_;
  double total = 0, biggest = 0;
  std::vector<double> prefix(static_cast<std::size_t>(p) + 1, 0.0);
  for (int r = 0; r < p; ++r) {
    total += block[static_cast<std::size_t>(r)];
    biggest = std::max(biggest, block[static_cast<std::size_t>(r)]);
    prefix[static_cast<std::size_t>(r) + 1] = total;
  }
  const double per = std::floor(total / p);  // SimGrid 3.32 decides on total / p
  enum { gb = 1, bruck = 2, ring = 3, neighbor = 4, pair = 5 };
  int alg;
  if (p == 2) alg = per < 2048 ? ring : per < 4096 ? pair : per < 8192 ? ring : pair;
  else if (p < 8) alg = per < 256 ? gb : per < 4096 ? neighbor : per < 8192 ? ring : per < 16384 ? neighbor : per < 262144 ? bruck : neighbor;
  else if (p < 16) alg = per < 1024 ? gb : bruck;
  else if (p < 32) alg = per < 128 ? gb : per < 262144 ? bruck : ring;
  else if (p < 64) alg = per < 256 ? gb : per < 8192 ? bruck : ring;
  else if (p < 128) alg = per < 256 ? gb : per < 4096 ? bruck : ring;
  else if (p < 256) alg = per < 1024 ? bruck : per < 65536 ? neighbor : ring;
  else if (p < 512) alg = per < 1024 ? bruck : ring;
  else if (p < 1024) alg = per < 512 ? bruck : per < 1024 ? gb : per < 4096 ? bruck : per < 1048576 ? neighbor : ring;
  else alg = per < 4096 ? bruck : neighbor;
  if (p == 1) return 0;
  if (alg == neighbor && p % 2) alg = ring;  // Open MPI switches to the ring for odd p
  const auto b = [&](int r) { return block[static_cast<std::size_t>(r)]; };
  const auto range = [&](int first, int count) {  // bytes of blocks first .. first + count - 1 (mod p)
    const int end = first + count;
    if (end <= p) return prefix[static_cast<std::size_t>(end)] - prefix[static_cast<std::size_t>(first)];
    return total - prefix[static_cast<std::size_t>(first)] + prefix[static_cast<std::size_t>(end - p)];
  };
  Round r;
  switch (alg) {
    case gb: {  // gatherv to rank 0 (linear: all at once), then a binomial bcast of everything
      for (int rr = 1; rr < p; ++rr) add(r, rr, 0, b(rr));
      return round_time(r) + cost_bcast(total, 0);
    }
    case bruck: {  // distance d = 1, 2, 4, ...: rank r sends the blocks it holds, r .. r + d - 1, to r - d
      double t = 0;
      for (int d = 1; d < p; d <<= 1) {
        const int cnt = std::min(d, p - d);
        r.clear();
        for (int rr = 0; rr < p; ++rr) add(r, rr, (rr - d + p) % p, range(rr, cnt));
        t += round_time(r);
      }
      return t;
    }
    case pair:
      add(r, 0, 1, b(0));
      add(r, 1, 0, b(1));
      return round_time(r);
    case ring: {  // p - 1 rounds; round j: rank r forwards block r - j to r + 1 (local copy free)
      if (p <= opt_.collective_samples) {
        double t = 0;
        for (int j = 0; j < p - 1; ++j) {
          r.clear();
          for (int rr = 0; rr < p; ++rr) add(r, rr, (rr + 1) % p, b((rr - j + p) % p));
          t += round_time(r);
        }
        return t;
      }
      for (int rr = 0; rr < p; ++rr) add(r, rr, (rr + 1) % p, biggest);
      return (p - 1) * round_time(r);
    }
    default: {  // neighbour exchange: own block first, then two blocks (the largest pair: an upper bound)
      const int later = p / 2 - 1, b_rounds = (later + 1) / 2, a_rounds = later / 2;
      const auto two = [&](int) { return 2 * biggest; };
      return round_time(neighbour_round(p, true, b, two, true)) +
             b_rounds * round_time(neighbour_round(p, false, b, two, false)) +
             a_rounds * round_time(neighbour_round(p, true, b, two, false));
    }
  }
}

double ModelWorld::cost_barrier() {
  const int p = p_;
  if (p == 1) return 0;
  Round r;
  const auto rdb = [&]() {  // recursive doubling of empty messages among the first pof2 ranks;
    // the ranks beyond pof2 pair with rank - pof2 before and after (Open MPI's extra steps)
    const int pof2 = floor_pow2(p), rem = p - pof2;
    double t = 0;
    r.clear();
    for (int i = 0; i < rem; ++i) add(r, pof2 + i, i, 0);
    t += round_time(r);
    for (int mask = 1; mask < pof2; mask <<= 1) {
      r.clear();
      for (int i = 0; i < pof2; ++i) add(r, i, i ^ mask, 0);
      t += round_time(r);
    }
    r.clear();
    for (int i = 0; i < rem; ++i) add(r, i, pof2 + i, 0);
    return t + round_time(r);
  };
  const auto bruck = [&]() {
    double t = 0;
    for (int d = 1; d < p; d <<= 1) {
      r.clear();
      for (int i = 0; i < p; ++i) add(r, i, (i + d) % p, 0);
      t += round_time(r);
    }
    return t;
  };
  const auto tree = [&]() {  // up: r + jump sends to r (r a multiple of 2 jump); down: the reverse
    int depth = 1;
    while (depth < p) depth <<= 1;
    double t = 0;
    for (int jump = 1; jump < depth; jump <<= 1) {
      r.clear();
      for (int i = 0; i + jump < p; i += 2 * jump) add(r, i + jump, i, 0);
      t += round_time(r);
      for (auto& m : r) std::swap(m.src, m.dst);
      t += round_time(r);
    }
    return t;
  };
  if (p == 2) {
    add(r, 0, 1, 0);
    add(r, 1, 0, 0);
    return round_time(r);
  }
  if (p < 4) return rdb();
  if (p < 8) {  // linear: everyone to rank 0, then rank 0 to everyone
    for (int i = 1; i < p; ++i) add(r, i, 0, 0);
    double t = round_time(r);
    for (auto& m : r) std::swap(m.src, m.dst);
    return t + round_time(r);
  }
  if (p < 64) return rdb();
  if (p < 256) return bruck();
  if (p < 512) return tree();
  if (p < 1024) return bruck();
  if (p < 4096) return tree();
  return bruck();
}

double ModelWorld::collective_cost(ModelTransport::Op op, std::size_t bytes) {
  using Op = ModelTransport::Op;
  if (op == Op::allgatherv_shared) op = Op::allgatherv;  // timed alike
  const std::uint64_t key = (static_cast<std::uint64_t>(op) << 56) ^ static_cast<std::uint64_t>(bytes);
  if (op != Op::allgatherv) {
    auto it = costs_.find(key);
    if (it != costs_.end()) return it->second;
  }
  double c = 0;
  const auto b = static_cast<double>(bytes);
  switch (op) {
    case Op::allreduce_max:
    case Op::allreduce_sum: c = cost_allreduce(b); break;
    case Op::allgather: c = cost_allgather(b); break;
    case Op::allgatherv: return cost_allgatherv(std::vector<double>(static_cast<std::size_t>(p_), b));
    case Op::barrier: c = cost_barrier(); break;
    default: throw Error(std::string("model engine: ") + op_name(op) + " is not a collective");
  }
  costs_.emplace(key, c);
  return c;
}

}  // namespace radixk::models
