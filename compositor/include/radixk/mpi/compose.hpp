// Radix-k compositing over MPI: the library's API (binary swap and
// direct-send are the same code with other k lists). One call composites
// one frame:
//
//   radixk::mpi::Compositor<radixk::RGBA32F> c;          // keep it: buffers are reused across frames
//   auto& piece = c.compose(comm, image, boxes, order, cfg);  // image: EncodedView (or Raster + boxes)
//   // piece.view(): this rank's contiguous rows of the final image
//   auto stats = c.stats();                                // per rank, per round
//   auto img = c.gather(comm, 0);                          // optional: whole image on rank 0
//
// The frame itself is the round engine (radixk/compositor.hpp: what a call
// does, in order, and what it sends) over MpiTransport (mpi/transport.hpp):
// blocking MPI calls on the given communicator, which is switched to
// MPI_ERRORS_RETURN for the call, so that an MPI failure is a radixk::mpi::MpiError.
#pragma once

#include <mpi.h>

#include <limits>
#include <vector>

#include "radixk/compositor.hpp"
#include "radixk/mpi/mpi_util.hpp"
#include "radixk/mpi/transport.hpp"

namespace radixk::mpi {

using radixk::Phase;
using radixk::phase_name;
using radixk::PhaseEvent;
using radixk::RankStats;
using radixk::RoundStats;

template <class F>
class Compositor : public BasicCompositor<F, MpiTransport> {
  using Base = BasicCompositor<F, MpiTransport>;

 public:
  using Base::Base;

  /// Composites `image` (this rank's encoded image of the full frame, in the
  /// given pixel format) with every rank of `comm`. `boxes` are this rank's
  /// bounding boxes (used for balancing and L; they must cover the image's
  /// nonempty pixels). `order` lists ranks front to back. Returns this
  /// rank's piece of the final image, valid until the next call.
  const EncodedImage<F>& compose(MPI_Comm comm, const EncodedView<F>& image, const std::vector<Box>& boxes,
                                 const VisibilityOrder& order, const ComposeConfig& cfg) {
    ErrorsReturn guard(comm);
    MpiTransport t(comm);
    this->compose_task(t, image, boxes, order, cfg).run_blocking();
    return this->piece();
  }

  /// Encodes `raster` inside `boxes` first (its time: encode_s()); the
  /// encoded input is kept here, so the returned piece stays valid.
  const EncodedImage<F>& compose(MPI_Comm comm, const Raster<F>& raster, const std::vector<Box>& boxes,
                                 const VisibilityOrder& order, const ComposeConfig& cfg) {
    ErrorsReturn guard(comm);
    MpiTransport t(comm);
    this->compose_task(t, raster, boxes, order, cfg).run_blocking();
    return this->piece();
  }

  /// Gathers every rank's piece to `root` (MPI_Gather of sizes, then
  /// MPI_Gatherv of the serialised pieces) and assembles the image there.
  /// Returns an empty raster on other ranks.
  Raster<F> gather(MPI_Comm comm, int root) {

    ErrorsReturn guard(comm);
    const double t0 = MPI_Wtime();
    int p = 1, rank = 0;
    RADIXK_MPI(MPI_Comm_size(comm, &p));
    RADIXK_MPI(MPI_Comm_rank(comm, &rank));
    const EncodedView<F> mine = this->cur_ptr_->view();
    const std::size_t n = serialized_size(mine);
    if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw Error("gather: this rank's piece is " + std::to_string(n) + " bytes, more than MPI_Gatherv can count");
    unsigned char* buf = this->send_.reserve(n);
    serialize(mine, 0xFFFFFFFEu, buf, n, PayloadWork::pixels);
    int my = static_cast<int>(n);
    std::vector<int> counts, displs;
    if (rank == root) counts.resize(static_cast<std::size_t>(p));
    RADIXK_MPI(MPI_Gather(&my, 1, MPI_INT, counts.data(), 1, MPI_INT, root, comm));
    std::vector<std::uint64_t> all;
    if (rank == root) {
      displs.resize(static_cast<std::size_t>(p));
      long long total = 0;
      for (int i = 0; i < p; ++i) {
        displs[static_cast<std::size_t>(i)] = static_cast<int>(total);
        total += (counts[static_cast<std::size_t>(i)] + 7) / 8 * 8;
        if (total > std::numeric_limits<int>::max())
          throw Error("gather: the pieces add up to more than MPI_Gatherv can count (2 GiB); write pieces in parallel instead");
      }
      all.resize(static_cast<std::size_t>((total + 7) / 8));
    }
    RADIXK_MPI(MPI_Gatherv(buf, my, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, root, comm));
    Raster<F> img;
    if (rank == root) {
      img = Raster<F>(mine.size);
      for (int i = 0; i < p; ++i) {
        const auto* b = reinterpret_cast<const unsigned char*>(all.data()) + displs[static_cast<std::size_t>(i)];
        WireExpect ex;
        ex.check_size = true;
        ex.size = mine.size;
        const EncodedView<F> pv = deserialize<F>(b, static_cast<std::size_t>(counts[static_cast<std::size_t>(i)]), ex);
        decode_into(pv, img);
      }
    }
    this->stats_.gather_s = MPI_Wtime() - t0;
    this->mark(Phase::gather, -1, t0, t0 + this->stats_.gather_s);
    return img;
  }
};

}  // namespace radixk::mpi
