// How the round engine (compositor.hpp) moves bytes: the transport concept.
//
// BasicCompositor<F, T> runs one frame of Radix-k for one rank as coroutines
// (task.hpp) and calls its transport T for everything that leaves the rank:
// point-to-point messages, the few collectives, the clock and the compute
// charge. Three transports exist:
//  - radixk::mpi::MpiTransport (mpi/transport.hpp): MPI on a communicator,
//    real pixels; its waits block, so the frame runs straight through;
//  - the same under SimGrid SMPI with the modeled payload (index-only pieces
//    sent from SMPI's shared buffer: true sizes, no bytes copied);
//  - radixk::models::ModelTransport (models/engine.hpp): every rank of a
//    modeled machine in one process; waits suspend the rank until the
//    network model says its messages arrived.
//
// A transport T provides (t is a T&, all sizes in bytes):
//
//   typename T::Request            default-constructible; T::null_request() is the inactive one
//   typename T::Status             what a completed receive reports
//   static constexpr int T::undefined          wait_any's index when no request is active
//   int  t.size(), t.rank()                     the ranks of the frame and this one
//   double t.now()                              this rank's clock (s)
//   void t.charge(double s, const ComposeConfig&)  compute time: MPI calls cfg.charge (SMPI
//                                               advances the simulated clock), the model its clock
//   void t.irecv(void* buf, size_t cap, int src, int tag, Request*, Bytes)
//   void t.isend(const void* buf, size_t n, int dst, int tag, Request*, Bytes)
//   size_t t.count(const Status&)               bytes of a completed receive
// and, as awaitables (co_await t.f(...); a blocking transport completes them in the call):
//   t.wait_any(int n, Request*, int* idx, Status*, int sleep_us)  completes one; its request
//                                               becomes null; *idx = T::undefined if none active
//   t.wait_all(int n, Request*, int sleep_us)   completes all (null ones are skipped)
//   t.wait(Request*, Status*)
//   t.send(const void*, size_t, int dst, int tag), t.recv(void*, size_t, int src, int tag)
//   t.allreduce_max(const long long* in, long long* out, int n)
//   t.allreduce_sum(const double* in, double* out, int n)
//   t.allgather(const int* in, int* out)        one int per rank, out has size() of them
//   t.allgatherv(const std::int64_t* in, int n, std::int64_t* out, const int* counts,
//                const int* displs)             counts and displs in elements, per rank
// and, optionally, for a transport that runs every rank in one process (the model engine):
//   bool t.shares_gathers()                     whether the call below gives every rank one object
//   t.allgatherv_shared(const std::int64_t* in, int n, const int* counts, const int* displs,
//                       std::shared_ptr<const Gathered>* out)   awaitable: allgatherv's result as
//                                               one Gathered that every rank's *out points to
// (the same collective as allgatherv, timed the same; the compositor then derives what every
// rank derives alike from the gathered boxes once, not once per rank).
//
// Bytes says whether a message's bytes are real (Bytes::real: the receiver
// reads them) or only its size matters (Bytes::modeled: the modeled
// payload's pieces, whose header and index travel through the modeled
// payload's directory; a transport may then copy nothing).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace radixk {

enum class Bytes { real, modeled };

/// The result of an allgatherv of int64 blocks: every rank's block at its displacement, with the
/// counts and displacements (elements). `shared`: one object that every rank of the frame holds
/// (allgatherv_shared), so `derived`, what the compositor computes from it alike on every rank,
/// is computed once for all of them; otherwise this rank's own copy and `derived` stays unused.
struct Gathered {
  std::vector<std::int64_t> data;
  std::vector<int> counts, displs;
  bool shared = false;
  mutable std::shared_ptr<void> derived;
};

}  // namespace radixk
