// radixk::mpi::MpiTransport: the round engine's transport (../transport.hpp)
// over an MPI communicator. Every wait and collective blocks in the call and
// returns an awaitable that is ready, so a frame runs straight through. Under
// SimGrid SMPI the same code is timed by SMPI (the clock is MPI_Wtime, the
// compute charge cfg.charge).
#pragma once

#include <mpi.h>

#include <chrono>
#include <coroutine>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <thread>

#include "radixk/config.hpp"
#include "radixk/mpi/mpi_util.hpp"
#include "radixk/transport.hpp"

namespace radixk::mpi {

class MpiTransport {
 public:
  using Request = MPI_Request;
  using Status = MPI_Status;
  static constexpr int undefined = MPI_UNDEFINED;
  static Request null_request() { return MPI_REQUEST_NULL; }
  using Ready = std::suspend_never;

  explicit MpiTransport(MPI_Comm comm) : comm_(comm) {
    RADIXK_MPI(MPI_Comm_size(comm_, &size_));
    RADIXK_MPI(MPI_Comm_rank(comm_, &rank_));
  }
  MPI_Comm comm() const { return comm_; }
  int size() const { return size_; }
  int rank() const { return rank_; }
  double now() const { return MPI_Wtime(); }
  void charge(double seconds, const ComposeConfig& cfg) const {
    if (cfg.charge && seconds > 0) cfg.charge(seconds, cfg.charge_ctx);
  }

  void irecv(void* buf, std::size_t cap, int src, int tag, Request* req, Bytes = Bytes::real) {
    RADIXK_MPI(MPI_Irecv(buf, count_of(cap), MPI_BYTE, src, tag, comm_, req));
  }
  void isend(const void* buf, std::size_t n, int dst, int tag, Request* req, Bytes = Bytes::real) {
    RADIXK_MPI(MPI_Isend(buf, count_of(n), MPI_BYTE, dst, tag, comm_, req));
  }
  std::size_t count(const Status& st) const {
    int c = 0;
    RADIXK_MPI(MPI_Get_count(&st, MPI_BYTE, &c));
    return static_cast<std::size_t>(c);
  }

  /// MPI_Waitany, or with sleep_us > 0 MPI_Testany polls with a sleep between them
  /// (ComposeConfig::wait_sleep_us).
  Ready wait_any(int n, Request* reqs, int* idx, Status* st, int sleep_us) {
    if (sleep_us <= 0) {
      RADIXK_MPI(MPI_Waitany(n, reqs, idx, st));
      return {};
    }
    for (;;) {
      int flag = 0;
      RADIXK_MPI(MPI_Testany(n, reqs, idx, &flag, st));
      if (flag) return {};
      std::this_thread::sleep_for(std::chrono::microseconds(sleep_us));
    }
  }
  Ready wait_all(int n, Request* reqs, int sleep_us) {
    if (sleep_us <= 0) {
      RADIXK_MPI(MPI_Waitall(n, reqs, MPI_STATUSES_IGNORE));
      return {};
    }
    for (;;) {
      int flag = 0;
      RADIXK_MPI(MPI_Testall(n, reqs, &flag, MPI_STATUSES_IGNORE));
      if (flag) return {};
      std::this_thread::sleep_for(std::chrono::microseconds(sleep_us));
    }
  }
  Ready wait(Request* req, Status* st) {
    RADIXK_MPI(MPI_Wait(req, st));
    return {};
  }
  Ready send(const void* buf, std::size_t n, int dst, int tag) {
    RADIXK_MPI(MPI_Send(buf, count_of(n), MPI_BYTE, dst, tag, comm_));
    return {};
  }
  Ready recv(void* buf, std::size_t cap, int src, int tag) {
    RADIXK_MPI(MPI_Recv(buf, count_of(cap), MPI_BYTE, src, tag, comm_, MPI_STATUS_IGNORE));
    return {};
  }
  Ready allreduce_max(const long long* in, long long* out, int n) {
    RADIXK_MPI(MPI_Allreduce(in, out, n, MPI_LONG_LONG, MPI_MAX, comm_));
    return {};
  }
  Ready allreduce_sum(const double* in, double* out, int n) {
    RADIXK_MPI(MPI_Allreduce(in, out, n, MPI_DOUBLE, MPI_SUM, comm_));
    return {};
  }
  Ready allgather(const int* in, int* out) {
    RADIXK_MPI(MPI_Allgather(in, 1, MPI_INT, out, 1, MPI_INT, comm_));
    return {};
  }
  Ready allgatherv(const std::int64_t* in, int n, std::int64_t* out, const int* counts, const int* displs) {
    RADIXK_MPI(MPI_Allgatherv(in, n, MPI_INT64_T, out, counts, displs, MPI_INT64_T, comm_));
    return {};
  }

 private:
  static int count_of(std::size_t n) {
    return static_cast<int>(std::min<std::size_t>(n, static_cast<std::size_t>(std::numeric_limits<int>::max())));
  }
  MPI_Comm comm_;
  int size_ = 1, rank_ = 0;
};

}  // namespace radixk::mpi
