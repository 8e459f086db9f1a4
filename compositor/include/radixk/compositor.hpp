// The round engine: Radix-k compositing of one frame for one rank (binary
// swap and direct-send are the same code with other k lists), written once
// as coroutines (task.hpp) over a transport T (transport.hpp) that moves the
// bytes: MPI (radixk/mpi/compose.hpp: radixk::mpi::Compositor, the library's
// API), SimGrid SMPI with the modeled payload, or the model engine
// (radixk/models/engine.hpp), which runs every rank of a modelled machine in
// one process. The round logic below does not know which.
//
// What a frame does, in order (see METHOD.md and the schedule in schedule.hpp):
//   1. validate: every rank checks its input; one all-reduce agrees that
//      all are valid and have the same image size and pixel format;
//   2. L (when balancing may be used): each participant learns its group's
//      boxes (k - 1 small messages), computes its first-round work, and two
//      reductions give L = (sigma / mu) / r;
//   3. boxes of all ranks are gathered (all-gather) only when balancing
//      is on for this frame;
//   4. fold (binary swap at a p that is not a power of two);
//   5. each round: split the region (even rows, or the local work partition),
//      post every receive, send the k - 1 pieces in staggered order, and
//      composite each piece as soon as it and its neighbour in visibility
//      order are in (wait-any), pairwise in a tree that keeps the order;
//      with balancing, then redistribute to the global partition;
//   6. the piece is this rank's part of the final image.
// With interlacing (ComposeConfig::interlace, interlace.hpp) the input is
// permuted by blocks of rows before step 2 (L is then the interlaced
// frame's), the rounds composite the interlaced frame, and one more exchange
// (the restore) moves each row of the final pieces to its real owner; it is
// counted as the last round's redistribution (RoundStats::redistribute_s,
// redistributed_bytes), balancing, the only other one, being off then.
//
// Messages: one per piece (header + index + pixels, serialize.hpp); tags
// carry the round; a piece larger than the receiver's buffer (ReceivePolicy)
// is preceded by a 48-byte announcement. Partners are computed by arithmetic
// on ranks (no sub-communicators), and nothing a rank holds grows with p
// unless balancing is on.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <concepts>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <numeric>
#include <unordered_map>
#include <vector>

#include "radixk/composite.hpp"
#include "radixk/config.hpp"
#include "radixk/interlace.hpp"
#include "radixk/partition.hpp"
#include "radixk/schedule.hpp"
#include "radixk/task.hpp"
#include "radixk/transport.hpp"
#include "radixk/serialize.hpp"
#include "radixk/visibility_order.hpp"

namespace radixk {

/// One interval of one rank's time line (for per-rank timelines).
enum class Phase { validate, measure_L, gather_boxes, fold, send, wait, composite, redistribute, gather };
inline const char* phase_name(Phase p) {
  static constexpr const char* names[] = {"validate", "measure_L", "gather_boxes", "fold",  "send",
                                          "wait",     "composite", "redistribute", "gather"};
  return names[static_cast<int>(p)];
}
struct PhaseEvent {
  Phase phase;
  int round;  ///< -1 outside the rounds
  double t0, t1;
};

/// What one rank did in one round.
struct RoundStats {
  int k = 0;
  PixelRange region;              ///< what the group held entering the round
  PixelRange piece;               ///< what this rank kept
  double compute_s = 0;           ///< compositing (the paper's Computation)
  double wait_s = 0;              ///< waiting on messages (CommWait)
  double send_s = 0;              ///< serialising and posting sends
  double redistribute_s = 0;      ///< balancing: moving parts to the global partition
  std::uint64_t messages_sent = 0;
  std::uint64_t bytes_sent = 0;       ///< on the wire, RLE
  std::uint64_t bytes_raw = 0;        ///< the same pieces as rasters (no RLE)
  std::uint64_t bytes_received = 0;
  std::uint64_t redistributed_bytes = 0;
  std::uint64_t blended = 0;
  std::uint64_t copied = 0;
  std::uint64_t announcements = 0;    ///< pieces too large for the receive buffer
  double predicted_imbalance = 1;     ///< of this rank's group partition (balancing), else 1
  std::uint64_t work = 0;             ///< pixels composited (blended + copied)
};

/// What one rank did in one frame.
struct RankStats {
  int rank = 0;
  int position = 0;
  bool participant = true;
  std::vector<int> ks;
  bool balanced = false;
  double L = -1;               ///< < 0: not measured
  double validate_s = 0;
  double L_s = 0;              ///< measuring L (box exchange + reductions)
  double gather_boxes_s = 0;
  double fold_s = 0;
  double total_s = 0;          ///< compose() from entry to return
  double gather_s = 0;         ///< gather() to the root
  std::uint64_t fold_bytes = 0;
  std::vector<RoundStats> rounds;
  std::vector<PhaseEvent> events;  ///< filled when ComposeConfig::record_events
  PixelRange final_piece;
  double interlace_s = 0;          ///< permuting the input (interlacing)
  double restore_s = 0;            ///< the restore exchange (interlacing), also in the last round's redistribute_s
  std::uint64_t restore_bytes = 0; ///< sent by the restore, also in the last round's redistributed_bytes
  double compute_s() const { double s = 0; for (auto& r : rounds) s += r.compute_s; return s; }
  double wait_s() const { double s = 0; for (auto& r : rounds) s += r.wait_s; return s; }
  std::uint64_t bytes_sent() const { std::uint64_t s = 0; for (auto& r : rounds) s += r.bytes_sent + r.redistributed_bytes; return s + fold_bytes; }
};

namespace detail {

/// Byte buffer with 64-byte alignment and a pluggable allocator, grown only.
class ByteArena {
 public:
  explicit ByteArena(const PixelAllocator* a = nullptr) : buf_(a) {}
  unsigned char* reserve(std::size_t bytes) {
    buf_.reserve_discard((bytes + 15) / 16);
    return reinterpret_cast<unsigned char*>(buf_.data());
  }
  unsigned char* data() { return reinterpret_cast<unsigned char*>(buf_.data()); }

 private:
  struct alignas(16) Chunk {
    unsigned char b[16];
  };
  PixelBuffer<Chunk> buf_;
};

/// What every rank of a frame derives alike from the gathered boxes, kept in a shared Gathered
/// (its `derived`) so that one rank computes it for all: the partitions of regions by blocks'
/// boxes (a group's members compute the same ones), and per block stride the union rectangles of
/// every block of the frame (the global partitions' input, the same for every group of a round).
/// Valid because every rank composes a frame with the same schedule, order and image size.
struct PartitionMemo {
  struct Key {
    int first, end, step, parts;
    std::uint64_t begin, stop;
    bool operator==(const Key&) const = default;
  };
  struct KeyHash {
    std::size_t operator()(const Key& k) const noexcept {
      std::uint64_t h = 0x9e3779b97f4a7c15ull;
      for (std::uint64_t x : {static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.first)),
                              static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.end)),
                              static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.step)),
                              static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.parts)), k.begin, k.stop})
        h = (h ^ x) * 0x100000001b3ull + (h >> 29);
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_map<Key, Partition, KeyHash> partitions;
  std::unordered_map<int, std::vector<Box>> unions;  // blocks [0, q) of each stride
};

}  // namespace detail

template <class F, class T>
class BasicCompositor {
 public:
  using Pixel = typename F::Pixel;
  using Request = typename T::Request;
  using Status = typename T::Status;

  /// `alloc` (optional) provides pixel memory. `shared` is needed for the
  /// modeled payload only: it must return memory whose messages the
  /// transport neither copies nor stores (under SMPI, SMPI's shared malloc;
  /// the model engine copies no modeled bytes); see the transport notes below.
  explicit BasicCompositor(const PixelAllocator* alloc = nullptr, const PixelAllocator* shared = nullptr)
      : alloc_(alloc), cur_(alloc), next_(alloc), send_(alloc), recv_(alloc), shared_(shared) {}
  BasicCompositor(const BasicCompositor&) = delete;
  BasicCompositor& operator=(const BasicCompositor&) = delete;
  /// In the modeled payload, rank 0's compositor owns what every rank's
  /// uses: destroy it only after a collective that follows the last compose.
  ~BasicCompositor() {
    // Pieces of a frame that did not finish were not all released by their receivers.
    for (DirEntry& e : dir_owned_)
      if (e.released_by_receiver) std::free(const_cast<unsigned char*>(e.data));
    if (owned_shared_buf_ && shared_ && shared_->deallocate)
      shared_->deallocate(owned_shared_buf_, kSharedBytes, shared_->ctx);
  }

  /// One frame of this rank over transport `t` (which must outlive the
  /// task): composites `image` (this rank's encoded image of the full frame,
  /// in the given pixel format) with every rank of the transport. `boxes`
  /// are this rank's bounding boxes (used for balancing and L; they must
  /// cover the image's nonempty pixels). `order` lists ranks front to back.
  /// When the task is done, piece() is this rank's piece of the final image,
  /// valid until the next frame. Every argument must outlive the task.
  Task<void> compose_task(T& t, const EncodedView<F>& image, const std::vector<Box>& boxes,
                          const VisibilityOrder& order, const ComposeConfig& cfg);

  /// Encodes `raster` inside `boxes` first (its time: encode_s()); the
  /// encoded input is kept here, so the piece stays valid.
  Task<void> compose_task(T& t, const Raster<F>& raster, const std::vector<Box>& boxes,
                          const VisibilityOrder& order, const ComposeConfig& cfg) {
    t_ = &t;
    const double t0 = now();
    encode(raster, boxes, input_);
    charge(cfg.costs.encode_seconds(static_cast<double>(union_area(boxes))), cfg);  // before reading the clock:
    encode_s_ = now() - t0;  // under a simulator the charge is what advances it
    co_await compose_task(t, input_.view(), boxes, order, cfg);
  }

  /// Takes this rank's encoded input (kept here like the raster overload's). With the modeled
  /// payload its index is freed once round 0 has cut it into pieces (they own their runs): a
  /// caller that hands over every rank's input in one process (the model engine) holds no copy
  /// of any through the frame.
  Task<void> compose_task(T& t, EncodedImage<F>&& image, const std::vector<Box>& boxes, const VisibilityOrder& order,
                          const ComposeConfig& cfg) {
    input_ = std::move(image);
    co_await compose_task(t, input_.view(), boxes, order, cfg);
  }

  const RankStats& stats() const { return stats_; }
  double encode_s() const { return encode_s_; }
  const EncodedImage<F>& piece() const { return *cur_ptr_; }

 protected:
  T* t_ = nullptr;  // the transport of the frame in flight
  double now() const { return t_->now(); }
  void charge(double seconds, const ComposeConfig& cfg) const { t_->charge(seconds, cfg); }
  void charge_composite(const CompositeStats& st, const ComposeConfig& cfg) const {
    charge(cfg.costs.composite_seconds(static_cast<double>(st.blended), static_cast<double>(st.copied),
                                       static_cast<double>(st.steps)),
           cfg);
  }
  int tag(const ComposeConfig& cfg, int round, int kind) const { return cfg.tag_base + 4 * (round + 1) + kind; }
  void mark(Phase ph, int round, double t0, double t1) {
    if (record_) stats_.events.push_back({ph, round, t0, t1});
  }
  bool record_ = false;
  static constexpr std::uint32_t kFoldRound = 0xFFFFFFFFu;
  static constexpr std::uint32_t kRestoreRound = 0xFFFFFFFDu;  // gather uses 0xFFFFFFFE

  /// Agrees (one all-reduce) that every rank's input is valid; also
  /// carries rank 0's table and shared-buffer addresses to every rank
  /// (modeled transport).
  Task<void> validate_inputs(const EncodedView<F>& image, const std::vector<Box>& boxes, const VisibilityOrder& order,
                             const ComposeConfig& cfg, int p, int rank, std::uint64_t* shared_addrs);
  Task<double> measure_L(const Schedule& s, const VisibilityOrder& order, const std::vector<Box>& boxes,
                         const ImageSize& size, const ComposeConfig& cfg, int v);
  Task<void> gather_boxes(const std::vector<Box>& boxes, int p);
  void boxes_of_positions(const Schedule& s, const VisibilityOrder& order, int u0, int count, std::vector<Box>& out) const;
  /// Appends the union (as disjoint rectangles) of the boxes of participants [u0, u0 + count).
  void block_union(const Schedule& s, const VisibilityOrder& order, int u0, int count, std::vector<Box>& out) const {
    boxes_of_positions(s, order, u0, count, scratch_boxes_);
    append_union_rectangles(scratch_boxes_, out);
  }
  mutable std::vector<Box> scratch_boxes_;
  Task<void> fold(const Schedule& s, const VisibilityOrder& order, const ComposeConfig& cfg, int v);
  /// Interlacing: moves every row of this rank's final piece (of the
  /// interlaced frame) to its real owner and assembles the real piece.
  Task<void> restore(const Schedule& s, const VisibilityOrder& order, const ComposeConfig& cfg, const RowInterlace& il,
                     int v, RoundStats& rs);

  /// One exchange among `members` (ranks, front to back; this rank is
  /// index `me`): this rank sends its piece out_ranges[j] to member j and
  /// receives in_ranges[j] from member j (both skip j == me, and empty ranges
  /// when `skip_empty`), then composites (blend) or joins (concat) its own
  /// piece with what arrived, in member order, into `result`.
  enum class Combine { blend, concat };
  Task<void> exchange(const std::vector<int>& members, int me, const std::vector<PixelRange>& out_ranges,
                      const std::vector<PixelRange>& in_ranges, const EncodedView<F>& current, int round, int tag_kind,
                      bool skip_empty, Combine how, const ComposeConfig& cfg, EncodedImage<F>& result, RoundStats& rs,
                      bool redistribution);

  // Transport (see the comment above begin_transport).
  struct DirEntry {  // 16 bytes: p x (1 + 2 x the sum of the k) of them in one table
    const unsigned char* data = nullptr;
    std::uint32_t length = 0;  // a header and index; send_piece refuses a message over INT_MAX bytes
    bool released_by_receiver = false;  // data is malloc'ed by the sender and freed by the receiver
  };
  struct Inbox {
    int peer = 0;
    int state = 0;  // 0 idle, 1 posted, 2 body posted after an announcement, 3 done
    std::size_t dir_slot = 0;
    unsigned char* buf = nullptr;
    std::vector<std::uint64_t>* overflow = nullptr;
    Request req = T::null_request();
  };
  /// Chunks that never move while a frame is in flight (published addresses stay valid).
  class SideArena {
   public:
    unsigned char* allocate(std::size_t n) {
      n = (n + 15) / 16 * 16;
      if (chunks_.empty() || used_ + n > chunks_[cur_].size * 16) {
        ++cur_;
        if (cur_ >= chunks_.size()) chunks_.push_back(Chunk{std::max<std::size_t>(n, 1 << 20) / 16 + 1});
        else if (chunks_[cur_].size * 16 < n) chunks_[cur_] = Chunk{n / 16 + 1};
        used_ = 0;
      }
      unsigned char* p = reinterpret_cast<unsigned char*>(chunks_[cur_].data.get()) + used_;
      used_ += n;
      return p;
    }
    void reset() {
      cur_ = static_cast<std::size_t>(-1);
      used_ = 0;
      if (!chunks_.empty()) cur_ = 0;
    }

   private:
    struct alignas(16) Block {
      unsigned char b[16];
    };
    struct Chunk {
      explicit Chunk(std::size_t blocks = 0) : size(blocks), data(new Block[blocks]) {}
      std::size_t size;
      std::unique_ptr<Block[]> data;
    };
    std::vector<Chunk> chunks_;
    std::size_t cur_ = static_cast<std::size_t>(-1);
    std::size_t used_ = 0;
  };
  void begin_transport(const Schedule& s, const ComposeConfig& cfg, int p, int rank, const ImageSize& size);
  void post_recv(Inbox& in, std::size_t capacity, int tag_piece);
  /// Handles a completed receive: false when it was an announcement (the
  /// piece's receive is then posted in in.req), true with `out` set otherwise.
  bool complete_recv(Inbox& in, const Status& st, const WireExpect& ex, int tag_body,
                     const ComposeConfig& cfg, EncodedView<F>& out, RoundStats& rs);
  /// released: (modeled payload) the receiver calls release_piece once it has composited it.
  void send_piece(const EncodedView<F>& pv, int peer, std::uint32_t round, int tag_piece, int tag_body,
                  std::size_t their_capacity, std::size_t my_slot, unsigned char* buf, const ComposeConfig& cfg,
                  std::vector<Request>& reqs, RoundStats& rs, bool redistribution, bool released = false);
  static constexpr std::size_t kSharedBytes = 4096;
  static constexpr std::size_t kNoSlots = std::numeric_limits<std::size_t>::max();  // slot_base_: none
  static constexpr std::size_t kMaxCount = static_cast<std::size_t>(std::numeric_limits<int>::max());

  const PixelAllocator* alloc_;
  EncodedImage<F> input_;
  EncodedImage<F> cur_, next_;
  EncodedImage<F>* cur_ptr_ = &cur_;  // holds current_ unless current_ is still the caller's input (nullptr)
  EncodedView<F> current_;             // what this rank holds now
  /// The image buffer not holding current_.
  EncodedImage<F>& spare() { return cur_ptr_ == &cur_ ? next_ : cur_; }
  void hold(EncodedImage<F>& img) {
    cur_ptr_ = &img;
    current_ = img.view();
  }
  EncodedImage<F> fold_in_;
  std::vector<SubImage<F>> pieces_;
  std::vector<std::unique_ptr<EncodedImage<F>>> tree_;  // internal nodes of the order-keeping tree
  detail::ByteArena send_, recv_;
  // Announced bodies' buffers (real payload only), one a peer: stable addresses, and nothing
  // allocated for a compositor that never needs one (a std::deque allocates on construction,
  // which every rank of one process pays).
  std::vector<std::unique_ptr<std::vector<std::uint64_t>>> overflow_;
  std::vector<std::uint64_t>* overflow_at(std::size_t i) {
    while (overflow_.size() <= i) overflow_.push_back(std::make_unique<std::vector<std::uint64_t>>());
    return overflow_[i].get();
  }
  std::vector<Request> reqs_;
  std::vector<Inbox> inbox_;
  bool modeled_ = false;
  int rank_ = 0;
  const PixelAllocator* shared_ = nullptr;
  void* shared_buf_ = nullptr;        // rank 0's, used by every rank
  void* owned_shared_buf_ = nullptr;  // rank 0 only
  std::vector<DirEntry> dir_owned_;  // rank 0: the table
  DirEntry* dir_ = nullptr;
  std::size_t dir_capacity_ = 0;
  int dir_p_ = 0;
  std::vector<std::size_t> slot_base_;
  std::size_t slots_per_rank_ = 0;
  std::size_t restore_slot_base_ = 0;  // modeled transport: the restore's slots follow the rounds'
  // Interlacing (reused across frames).
  EncodedImage<F> interlaced_;
  std::vector<SubImage<F>> il_scratch_;
  std::vector<RestorePart> il_sends_, il_recvs_, il_peer_parts_;
  std::vector<int> il_peers_;
  std::vector<std::unique_ptr<EncodedImage<F>>> il_compact_;
  // The modeled payload's headers and indices of sends whose receivers do not release them
  // (interlacing's restore): kept to the end of the frame. Those of the rounds and the fold are
  // allocated a piece each and freed by the receiver once composited (release_piece), so that
  // all ranks do not hold every round's indices to the end of the frame (intrepid 32,768 at
  // 64 MP: 538 MB; docs/netmodel.md).
  SideArena side_;
  /// A received piece (a round's or the fold's) is composited and no view into it is left.
  void release_piece(const Inbox& in) {
    DirEntry& e = dir_[static_cast<std::size_t>(in.peer) * slots_per_rank_ + in.dir_slot];
    if (!e.released_by_receiver) return;
    std::free(const_cast<unsigned char*>(e.data));
    e = DirEntry{};
  }
  // Every rank's boxes (4 int64 each), when balancing: gather_boxes' result, shared by every
  // rank when the transport shares gathers (then the partitions are memoized in it, below).
  std::shared_ptr<const Gathered> gathered_;
  RankStats stats_;
  double encode_s_ = 0;
  int p_ = 1;
};

// ===========================================================================

template <class F, class T>
Task<void> BasicCompositor<F, T>::validate_inputs(const EncodedView<F>& image, const std::vector<Box>& boxes,
                                                  const VisibilityOrder& order, const ComposeConfig& cfg, int p,
                                                  int rank, std::uint64_t* shared_addrs) {
  // Local checks; the first failure is kept as a message and a flag, so that
  // every rank learns (through the reduction) that some rank failed.
  std::string local_error;
  try {
    cfg.validate();
    validate(image, cfg.payload);
    if (image.extent != full_range(image.size))
      throw Error("the input image covers " + to_string(image.extent) + ", not the whole " + to_string(image.size) +
                  " frame");
    validate_boxes(boxes, image.size);
    cfg.interlace.validate(image.size);
    if (order.size() != p)
      throw Error("the visibility order lists " + std::to_string(order.size()) + " ranks, the communicator has " +
                  std::to_string(p));
  } catch (const std::exception& e) {
    local_error = e.what();
  }
  // [w, -w, h, -h, failed-rank + 1, format, -format, rank 0's two shared addresses]
  long long v[9] = {image.size.width, -image.size.width, image.size.height, -image.size.height,
                    local_error.empty() ? 0 : rank + 1, static_cast<long long>(F::id), -static_cast<long long>(F::id),
                    rank == 0 ? static_cast<long long>(shared_addrs[0]) : 0,
                    rank == 0 ? static_cast<long long>(shared_addrs[1]) : 0};
  long long r[9];
  co_await t_->allreduce_max(v, r, 9);
  shared_addrs[0] = static_cast<std::uint64_t>(r[7]);
  shared_addrs[1] = static_cast<std::uint64_t>(r[8]);
  if (!local_error.empty()) throw Error("rank " + std::to_string(rank) + ": " + local_error);
  if (r[4] != 0) throw Error("rank " + std::to_string(r[4] - 1) + " reported invalid input (see its message)");
  if (r[0] != -r[1] || r[2] != -r[3])
    throw Error("image sizes differ across ranks: widths " + std::to_string(-r[1]) + ".." + std::to_string(r[0]) +
                ", heights " + std::to_string(-r[3]) + ".." + std::to_string(r[2]) +
                "; every rank must composite the same frame size");
  if (r[5] != -r[6]) throw Error("ranks use different pixel formats; every rank must use the same one");
}

template <class F, class T>
void BasicCompositor<F, T>::boxes_of_positions(const Schedule& s, const VisibilityOrder& order, int u0, int count,
                                       std::vector<Box>& out) const {
  // Boxes of participants [u0, u0 + count), with a folded partner's boxes
  // counted with the participant that absorbed it.
  out.clear();
  const Gathered& g = *gathered_;
  auto add_rank = [&](int rank) {
    const auto ur = static_cast<std::size_t>(rank);
    for (int i = 0; i < g.counts[ur] / 4; ++i) {
      const std::int64_t* b = &g.data[static_cast<std::size_t>(g.displs[ur] + 4 * i)];
      out.push_back({b[0], b[1], b[2], b[3]});
    }
  };
  for (int u = u0; u < u0 + count; ++u) {
    const int v = s.fold().position_of_participant(u);
    add_rank(order.rank_at(v));
    if (s.fold().receives(v)) add_rank(order.rank_at(v + 1));
  }
}

template <class F, class T>
Task<void> BasicCompositor<F, T>::gather_boxes(const std::vector<Box>& boxes, int p) {
  std::vector<std::int64_t> mine;
  mine.reserve(boxes.size() * 4);
  for (const Box& b : boxes) {
    if (b.empty()) continue;
    mine.insert(mine.end(), {b.x0, b.y0, b.x1, b.y1});
  }
  int n = static_cast<int>(mine.size());
  gathered_.reset();  // the last frame's (shared: the last holder frees it)
  std::vector<int> counts(static_cast<std::size_t>(p), 0), displs(static_cast<std::size_t>(p), 0);
  co_await t_->allgather(&n, counts.data());
  long long total = 0;
  for (int i = 0; i < p; ++i) {
    displs[static_cast<std::size_t>(i)] = static_cast<int>(total);
    total += counts[static_cast<std::size_t>(i)];
  }
  if (total > (1LL << 30)) throw Error("too many boxes to gather for load balancing (" + std::to_string(total / 4) + ")");
  if constexpr (requires(T& t, std::shared_ptr<const Gathered>* out) {
                  { t.shares_gathers() } -> std::convertible_to<bool>;
                  t.allgatherv_shared(mine.data(), n, counts.data(), displs.data(), out);
                }) {
    if (t_->shares_gathers()) {
      co_await t_->allgatherv_shared(mine.data(), n, counts.data(), displs.data(), &gathered_);
      co_return;
    }
  }
  auto g = std::make_shared<Gathered>();
  g->data.resize(static_cast<std::size_t>(total));
  co_await t_->allgatherv(mine.data(), n, g->data.data(), counts.data(), displs.data());
  g->counts = std::move(counts);
  g->displs = std::move(displs);
  gathered_ = std::move(g);
}

template <class F, class T>
Task<double> BasicCompositor<F, T>::measure_L(const Schedule& s, const VisibilityOrder& order,
                                              const std::vector<Box>& boxes, const ImageSize& size,
                                              const ComposeConfig& cfg, int v) {
  // Each participant's first-round work (even split) needs the boxes of its
  // group: members exchange their box lists (small messages), a folded
  // position sends its boxes to the front of its pair first.
  std::vector<std::int64_t> mine;
  for (const Box& b : boxes)
    if (!b.empty()) mine.insert(mine.end(), {b.x0, b.y0, b.x1, b.y1});
  const int t = tag(cfg, -1, 2);
  constexpr std::size_t I64 = sizeof(std::int64_t);
  const FoldPlan& fp = s.fold();
  if (fp.sends(v)) {
    const int n = static_cast<int>(mine.size());
    co_await t_->send(&n, sizeof n, order.rank_at(v - 1), t + 1);
    if (n > 0) co_await t_->send(mine.data(), I64 * static_cast<std::size_t>(n), order.rank_at(v - 1), t);
  } else if (fp.receives(v)) {
    int n = 0;
    co_await t_->recv(&n, sizeof n, order.rank_at(v + 1), t + 1);
    const std::size_t old = mine.size();
    mine.resize(old + static_cast<std::size_t>(n));
    if (n > 0)
      co_await t_->recv(mine.data() + old, I64 * static_cast<std::size_t>(n), order.rank_at(v + 1), t);
  }
  double work = 0;
  const bool part = s.participates(v);
  if (part && s.rounds() > 0) {
    const int k = s.k(0);
    const int me = s.index_in_group(v, 0);
    // Sizes first (one int each way), then the lists.
    std::vector<int> counts(static_cast<std::size_t>(k), 0);
    reqs_.clear();
    const int n = static_cast<int>(mine.size());
    for (int j = 0; j < k; ++j) {
      if (j == me) continue;
      reqs_.push_back(T::null_request());
      t_->irecv(&counts[static_cast<std::size_t>(j)], sizeof(int), order.rank_at(s.group_member(v, 0, j)), t + 1,
                &reqs_.back(), Bytes::real);
    }
    for (int i = 1; i < k; ++i) {
      const int j = (me + i) % k;
      reqs_.push_back(T::null_request());
      t_->isend(&n, sizeof n, order.rank_at(s.group_member(v, 0, j)), t + 1, &reqs_.back(), Bytes::real);
    }
    co_await t_->wait_all(static_cast<int>(reqs_.size()), reqs_.data(), 0);
    counts[static_cast<std::size_t>(me)] = n;
    std::vector<int> displs(static_cast<std::size_t>(k), 0);
    for (int j = 1; j < k; ++j) displs[static_cast<std::size_t>(j)] = displs[static_cast<std::size_t>(j - 1)] + counts[static_cast<std::size_t>(j - 1)];
    std::vector<std::int64_t> group(static_cast<std::size_t>(displs.back() + counts.back()));
    std::copy(mine.begin(), mine.end(), group.begin() + displs[static_cast<std::size_t>(me)]);
    reqs_.clear();
    for (int j = 0; j < k; ++j) {
      if (j == me || counts[static_cast<std::size_t>(j)] == 0) continue;
      reqs_.push_back(T::null_request());
      t_->irecv(group.data() + displs[static_cast<std::size_t>(j)],
                I64 * static_cast<std::size_t>(counts[static_cast<std::size_t>(j)]),
                order.rank_at(s.group_member(v, 0, j)), t, &reqs_.back(), Bytes::real);
    }
    if (n > 0)
      for (int i = 1; i < k; ++i) {
        const int j = (me + i) % k;
        reqs_.push_back(T::null_request());
        t_->isend(mine.data(), I64 * static_cast<std::size_t>(n), order.rank_at(s.group_member(v, 0, j)), t,
                  &reqs_.back(), Bytes::real);
      }
    co_await t_->wait_all(static_cast<int>(reqs_.size()), reqs_.data(), 0);
    std::vector<Box> gb;
    for (std::size_t i = 0; i + 3 < group.size(); i += 4) gb.push_back({group[i], group[i + 1], group[i + 2], group[i + 3]});
    if (cfg.interlace.on()) gb = make_row_interlace(cfg.interlace, s, size).permute_boxes(gb);  // the interlaced frame's work
    work = static_cast<double>(work_in(gb, size, s.piece(v, 0, me, size)));
  }
  double in[3] = {part ? work : 0.0, part ? work * work : 0.0, part ? 1.0 : 0.0};
  double out[3];
  co_await t_->allreduce_sum(in, out, 3);
  co_return balance_indicator_L(out[0], out[1], static_cast<std::int64_t>(out[2]), std::max(1, s.rounds()));
}

// ---------------------------------------------------------------------------
// Moving pieces. Two transports:
//  - real payload: a message is the serialised piece (header, index,
//    pixels); a piece larger than the receiver's buffer (ReceivePolicy) is
//    announced first and follows in a second message;
//  - modeled payload (simulation only, under SMPI without privatization):
//    a message has the piece's true byte count but is sent from an SMPI
//    shared buffer, so SMPI neither copies nor stores its bytes; the header
//    and index, which the receiver needs for real, are published in the
//    sender's memory (a directory slot per message, in a table whose
//    address rank 0 broadcast once) before the send is posted, and read by
//    the receiver when the receive completes. Message sizes, counts and
//    timing are exactly those of the real payload.

template <class F, class T>
void BasicCompositor<F, T>::begin_transport(const Schedule& s, const ComposeConfig& cfg, int p, int rank,
                                    const ImageSize& size) {
  modeled_ = cfg.payload == PayloadWork::index_only;
  if (!modeled_) return;
  if (!shared_ || !shared_->allocate)
    throw Error("modeled payload needs a shared message allocator (the simulator's SMPI build provides it)");
  // Directory layout per rank: [fold][round 0: k_0 slots][redistribution 0: k_0 slots][round 1]...
  // The redistributions' slots only where balancing may happen (the same on every rank: cfg
  // and p are); without them a table of p x (1 + the sum of the k) entries.
  const bool redistributions = cfg.may_balance(p);
  slot_base_.assign(2 * static_cast<std::size_t>(s.rounds()) + 1, kNoSlots);
  std::size_t n = 1;
  for (int r = 0; r < s.rounds(); ++r) {
    slot_base_[2 * static_cast<std::size_t>(r)] = n;
    n += static_cast<std::size_t>(s.k(r));
    if (!redistributions) continue;
    slot_base_[2 * static_cast<std::size_t>(r) + 1] = n;
    n += static_cast<std::size_t>(s.k(r));
  }
  // [restore: one slot per destination] (interlacing)
  restore_slot_base_ = n;
  if (cfg.interlace.on()) n += static_cast<std::size_t>(restore_peer_bound(s, size));
  slots_per_rank_ = n;
  // The table: allocated by rank 0, its address handed to every rank by the
  // validation reduction; every rank knows (identically) whether the
  // current one is large enough.
  const std::size_t need = static_cast<std::size_t>(p) * n;
  if (need > dir_capacity_ || dir_p_ != p) {
    if (rank == 0) {
      for (DirEntry& e : dir_owned_)  // (pieces of a frame that did not finish)
        if (e.released_by_receiver) std::free(const_cast<unsigned char*>(e.data));
      dir_owned_.assign(need, DirEntry{});
    }
    dir_ = nullptr;  // set from the address after validation
    dir_capacity_ = need;
    dir_p_ = p;
  }
  side_.reset();
  // One shared buffer for every rank's messages (rank 0's, its address
  // handed out with the table's): one memory mapping in all, not one per rank.
  if (rank == 0 && !owned_shared_buf_) {
    owned_shared_buf_ = shared_->allocate(kSharedBytes, shared_->ctx);
    if (!owned_shared_buf_) throw std::bad_alloc();
  }
}

template <class F, class T>
void BasicCompositor<F, T>::post_recv(Inbox& in, std::size_t capacity, int tag_piece) {
  in.state = 1;
  if (modeled_) {
    // Nothing is written into a receive from a shared send buffer.
    t_->irecv(shared_buf_, std::min<std::size_t>(capacity, kMaxCount), in.peer, tag_piece, &in.req, Bytes::modeled);
  } else {
    t_->irecv(in.buf, capacity, in.peer, tag_piece, &in.req, Bytes::real);
  }
}

template <class F, class T>
bool BasicCompositor<F, T>::complete_recv(Inbox& in, const Status& st, const WireExpect& ex, int tag_body,
                                  const ComposeConfig& cfg, EncodedView<F>& out, RoundStats& rs) {
  const std::size_t count = t_->count(st);
  rs.bytes_received += static_cast<std::uint64_t>(count);
  if (modeled_) {
    const DirEntry& e = dir_[static_cast<std::size_t>(in.peer) * slots_per_rank_ + in.dir_slot];
    out = deserialize_header_index<F>(e.data, e.length, static_cast<std::size_t>(count), ex);
    in.state = 3;
    return true;
  }
  const unsigned char* buf = in.state == 2 ? reinterpret_cast<const unsigned char*>(in.overflow->data()) : in.buf;
  if (in.state == 1) {
    if (const std::size_t full = announced_size<F>(buf, static_cast<std::size_t>(count), ex)) {
      in.overflow->resize((full + 7) / 8);
      t_->irecv(in.overflow->data(), full, in.peer, tag_body, &in.req, Bytes::real);
      in.state = 2;
      return false;
    }
  }
  out = deserialize<F>(buf, static_cast<std::size_t>(count), ex, cfg.payload);
  in.state = 3;
  return true;
}

template <class F, class T>
void BasicCompositor<F, T>::send_piece(const EncodedView<F>& pv, int peer, std::uint32_t round, int tag_piece,
                               int tag_body, std::size_t their_capacity, std::size_t my_slot, unsigned char* buf,
                               const ComposeConfig& cfg, std::vector<Request>& reqs, RoundStats& rs,
                               bool redistribution, bool released) {
  const std::size_t n = serialized_size(pv);
  charge(cfg.costs.serialize_seconds(static_cast<double>(n)), cfg);
  std::uint64_t& bytes = redistribution ? rs.redistributed_bytes : rs.bytes_sent;
  bytes += n;
  if (!redistribution) rs.bytes_raw += static_cast<std::uint64_t>(pv.extent.size()) * sizeof(Pixel);
  rs.messages_sent += 1;
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error("a piece of " + std::to_string(n) + " bytes is larger than one MPI message can count");
  reqs.push_back(T::null_request());
  if (modeled_) {
    const std::size_t hi = serialized_header_index_size(pv);
    unsigned char* d = released ? static_cast<unsigned char*>(std::malloc(std::max<std::size_t>(hi, 1)))
                                : side_.allocate(hi);
    if (!d) throw std::bad_alloc();
    serialize_header_index(pv, round, d, hi);
    DirEntry& e = dir_[static_cast<std::size_t>(rank_) * slots_per_rank_ + my_slot];
    if (e.released_by_receiver) std::free(const_cast<unsigned char*>(e.data));  // (a frame that failed)
    e = DirEntry{d, static_cast<std::uint32_t>(hi), released};
    t_->isend(shared_buf_, n, peer, tag_piece, &reqs.back(), Bytes::modeled);
    return;
  }
  serialize(pv, round, buf, n, cfg.payload);
  if (n > their_capacity) {
    unsigned char* a = buf + (n + 15) / 16 * 16;
    serialize_announcement(pv, round, a, 64);
    t_->isend(a, kWireHeaderBytes, peer, tag_piece, &reqs.back(), Bytes::real);
    reqs.push_back(T::null_request());
    t_->isend(buf, n, peer, tag_body, &reqs.back(), Bytes::real);
    rs.messages_sent += 1;
    rs.announcements += 1;
    bytes += kWireHeaderBytes;
  } else {
    t_->isend(buf, n, peer, tag_piece, &reqs.back(), Bytes::real);
  }
}

template <class F, class T>
Task<void> BasicCompositor<F, T>::fold(const Schedule& s, const VisibilityOrder& order, const ComposeConfig& cfg,
                                       int v) {
  // The back of a pair sends its whole image to the front, which
  // composites it under its own; the same transport as the rounds.
  const FoldPlan& fp = s.fold();
  const int t_piece = tag(cfg, -1, 0), t_body = t_piece + 1;
  const EncodedView<F> mine = current_;
  const std::size_t cap = cfg.receive.template capacity<F>(mine.extent.size());
  RoundStats rs;
  std::vector<Request> reqs;
  if (fp.sends(v)) {
    const std::size_t n = serialized_size(mine);
    unsigned char* buf = modeled_ ? nullptr : send_.reserve(n + 64);
    send_piece(mine, order.rank_at(v - 1), kFoldRound, t_piece, t_body, cap, 0, buf, cfg, reqs, rs, false, true);
    co_await t_->wait_all(static_cast<int>(reqs.size()), reqs.data(), 0);
    stats_.fold_bytes = rs.bytes_sent;
    // No final piece: an empty image over an empty extent.
    EncodedImage<F>& none = spare();
    none.begin(mine.size, PixelRange{0, 0}, 0);
    none.finish(0);
    hold(none);
  } else if (fp.receives(v)) {
    inbox_.resize(1);
    Inbox& in = inbox_[0];
    in.peer = order.rank_at(v + 1);
    in.dir_slot = 0;
    in.buf = modeled_ ? nullptr : recv_.reserve(cap);
    in.overflow = modeled_ ? nullptr : overflow_at(0);  // (modeled pieces never overflow)
    WireExpect ex;
    ex.check_size = ex.check_extent = ex.check_round = true;
    ex.size = mine.size;
    ex.extent = mine.extent;
    ex.round = kFoldRound;
    post_recv(in, cap, t_piece);
    EncodedView<F> back;
    for (;;) {
      Status st;
      co_await t_->wait(&in.req, &st);
      if (complete_recv(in, st, ex, t_body, cfg, back, rs)) break;
    }
    EncodedImage<F>& out = spare();
    const CompositeStats cs = composite(mine, back, out, cfg.payload);
    charge_composite(cs, cfg);
    hold(out);
    if (modeled_) release_piece(in);  // `back` is not read again
  }
}

template <class F, class T>
Task<void> BasicCompositor<F, T>::restore(const Schedule& s, const VisibilityOrder& order, const ComposeConfig& cfg,
                                          const RowInterlace& il, int v, RoundStats& rs) {
  // The plan is arithmetic (interlace.hpp): what v sends, by destination,
  // and what it receives, in real row order. One message per destination:
  // the parts for it joined in real row order, as an image over [0, n).
  const double t0 = now();
  const EncodedView<F> held = current_;
  const ImageSize size = held.size;
  const auto W = static_cast<std::uint64_t>(size.width);
  const int t_piece = tag(cfg, s.rounds(), 0), t_body = t_piece + 1;
  restore_sends(s, il, size, v, il_sends_);
  restore_receives(s, il, size, v, il_recvs_);
  auto rows_px = [&](std::int64_t rows) { return static_cast<std::uint64_t>(rows) * W; };

  // --- receives: one per holder other than v, posted first
  std::vector<int> from;                // positions, ascending
  std::vector<std::uint64_t> from_px;   // pixels expected from each
  for (const RestorePart& r : il_recvs_) {
    if (r.peer == v) continue;
    auto it = std::lower_bound(from.begin(), from.end(), r.peer);
    const auto i = static_cast<std::size_t>(it - from.begin());
    if (it == from.end() || *it != r.peer) {
      from.insert(it, r.peer);
      from_px.insert(from_px.begin() + static_cast<std::ptrdiff_t>(i), 0);
    }
    from_px[i] += rows_px(r.rows);
  }
  const std::size_t nf = from.size();
  inbox_.resize(std::max<std::size_t>(nf, 1));
  std::vector<std::size_t> cap(nf), off(nf);
  std::size_t total = 0;
  for (std::size_t i = 0; i < nf; ++i) {
    cap[i] = modeled_ ? max_serialized_size<F>(from_px[i]) : cfg.receive.template capacity<F>(from_px[i]);
    off[i] = total;
    total += modeled_ ? 0 : (cap[i] + 15) / 16 * 16;
  }
  unsigned char* rbuf = modeled_ ? nullptr : recv_.reserve(std::max<std::size_t>(total, 16));
  reqs_.assign(nf, T::null_request());
  for (std::size_t i = 0; i < nf; ++i) {
    Inbox& in = inbox_[i];
    in.peer = order.rank_at(from[i]);
    if (modeled_) {  // my slot in the sender's directory: my index among its destinations
      restore_sends(s, il, size, from[i], il_peer_parts_);
      restore_peers(il_peer_parts_, from[i], il_peers_);
      const auto at = std::lower_bound(il_peers_.begin(), il_peers_.end(), v);
      if (at == il_peers_.end() || *at != v) throw Error("restore: the sender's plan has no part for this rank");
      in.dir_slot = restore_slot_base_ + static_cast<std::size_t>(at - il_peers_.begin());
    }
    in.buf = modeled_ ? nullptr : rbuf + off[i];
    in.overflow = modeled_ ? nullptr : overflow_at(i);
    post_recv(in, cap[i], t_piece);
    reqs_[i] = in.req;
  }

  // --- sends: cut the held piece at every part (ascending in the
  // interlaced frame, as split needs), then join each destination's parts
  std::vector<std::size_t> by_row(il_sends_.size());
  for (std::size_t i = 0; i < by_row.size(); ++i) by_row[i] = i;
  std::sort(by_row.begin(), by_row.end(),
            [&](std::size_t a, std::size_t b) { return il_sends_[a].permuted_row < il_sends_[b].permuted_row; });
  std::vector<PixelRange> cut(by_row.size());
  for (std::size_t i = 0; i < by_row.size(); ++i) {
    const RestorePart& r = il_sends_[by_row[i]];
    cut[i] = row_range(size, r.permuted_row, r.permuted_row + r.rows);
  }
  if (il_scratch_.size() < cut.size()) il_scratch_.resize(cut.size());
  split(held, cut.data(), cut.size(), il_scratch_.data());
  std::vector<EncodedView<F>> part_view(il_sends_.size());  // in il_sends_ order
  for (std::size_t i = 0; i < by_row.size(); ++i) part_view[by_row[i]] = il_scratch_[i].view();
  restore_peers(il_sends_, v, il_peers_);
  const std::size_t nt = il_peers_.size();
  while (il_compact_.size() < nt) il_compact_.push_back(std::make_unique<EncodedImage<F>>(alloc_));
  std::vector<EncodedView<F>> kept;  // parts that stay, real row order
  {
    std::size_t t = 0;
    for (std::size_t a = 0; a < il_sends_.size();) {
      std::size_t b = a;
      std::uint64_t n = 0;
      while (b < il_sends_.size() && il_sends_[b].peer == il_sends_[a].peer) n += rows_px(il_sends_[b++].rows);
      if (il_sends_[a].peer == v) {
        kept.assign(part_view.begin() + static_cast<std::ptrdiff_t>(a), part_view.begin() + static_cast<std::ptrdiff_t>(b));
      } else {
        join_views(part_view.data() + a, b - a, size, PixelRange{0, n}, *il_compact_[t], cfg.payload);
        ++t;
      }
      a = b;
    }
  }
  std::uint64_t copied = 0;
  for (std::size_t t = 0; t < nt; ++t) copied += il_compact_[t]->npixels();
  charge(cfg.costs.copy_seconds(static_cast<double>(copied)), cfg);
  std::vector<std::size_t> soff(nt, 0);
  std::size_t stotal = 0;
  if (!modeled_)
    for (std::size_t t = 0; t < nt; ++t) {
      soff[t] = stotal;
      stotal += (serialized_size(il_compact_[t]->view()) + 15) / 16 * 16 + 64;  // + room for an announcement
    }
  unsigned char* sbuf = modeled_ ? nullptr : send_.reserve(std::max<std::size_t>(stotal, 16));
  std::vector<Request> sreqs;
  sreqs.reserve(2 * nt);
  for (std::size_t t = 0; t < nt; ++t) {
    const EncodedView<F> cv = il_compact_[t]->view();
    send_piece(cv, order.rank_at(il_peers_[t]), kRestoreRound, t_piece, t_body,
               cfg.receive.template capacity<F>(cv.extent.size()), restore_slot_base_ + t,
               modeled_ ? nullptr : sbuf + soff[t], cfg, sreqs, rs, true);
  }
  stats_.restore_bytes = rs.redistributed_bytes;  // the restore is the last round's only redistribution

  // --- wait for every message, then assemble in real row order
  std::vector<EncodedView<F>> got(nf);
  for (std::size_t done = 0; done < nf;) {
    int idx = T::undefined;
    Status st;
    const double w0 = now();
    co_await t_->wait_any(static_cast<int>(nf), reqs_.data(), &idx, &st, 0);
    mark(Phase::redistribute, s.rounds() - 1, w0, now());
    if (idx == T::undefined) throw Error("restore: no pending receive left but parts missing");
    const auto i = static_cast<std::size_t>(idx);
    WireExpect ex;
    ex.check_size = ex.check_extent = ex.check_round = true;
    ex.size = size;
    ex.extent = PixelRange{0, from_px[i]};
    ex.round = kRestoreRound;
    Inbox& in = inbox_[i];
    const bool complete = complete_recv(in, st, ex, t_body, cfg, got[i], rs);
    reqs_[i] = in.state == 2 ? in.req : T::null_request();
    if (complete) ++done;
  }
  // Each message's parts, in the order they were joined (real row order).
  std::vector<std::vector<SubImage<F>>> pieces(nf);
  std::vector<std::size_t> next(nf, 0);
  for (std::size_t i = 0; i < nf; ++i) {
    std::vector<PixelRange> r;
    std::uint64_t at = 0;
    for (const RestorePart& p : il_recvs_)
      if (p.peer == from[i]) {
        r.push_back({at, at + rows_px(p.rows)});
        at += rows_px(p.rows);
      }
    pieces[i].resize(r.size());
    split(got[i], r.data(), r.size(), pieces[i].data());
  }
  std::vector<EncodedView<F>> parts;
  parts.reserve(il_recvs_.size());
  std::size_t k_at = 0;
  for (const RestorePart& p : il_recvs_) {
    if (p.peer == v) {
      if (k_at >= kept.size()) throw Error("restore: the plan keeps fewer parts than it receives from this rank");
      parts.push_back(kept[k_at++]);
    } else {
      const auto i = static_cast<std::size_t>(std::lower_bound(from.begin(), from.end(), p.peer) - from.begin());
      parts.push_back(pieces[i][next[i]++].view());
    }
  }
  const PixelRange mine = s.participates(v) ? s.final_piece(v, size) : PixelRange{0, 0};
  EncodedImage<F>& out = spare();
  const double c0 = now();
  join_views(parts.data(), parts.size(), size, mine, out, cfg.payload);
  charge(cfg.costs.copy_seconds(static_cast<double>(out.npixels())), cfg);
  mark(Phase::redistribute, s.rounds() - 1, c0, now());
  hold(out);
  const double w0 = now();
  if (!sreqs.empty()) co_await t_->wait_all(static_cast<int>(sreqs.size()), sreqs.data(), 0);
  mark(Phase::redistribute, s.rounds() - 1, w0, now());
  stats_.restore_s = now() - t0;
  rs.redistribute_s += stats_.restore_s;
}

template <class F, class T>
Task<void> BasicCompositor<F, T>::exchange(const std::vector<int>& members, int me,
                             const std::vector<PixelRange>& out_ranges, const std::vector<PixelRange>& in_ranges,
                             const EncodedView<F>& current, int round, int tag_kind, bool skip_empty, Combine how,
                             const ComposeConfig& cfg, EncodedImage<F>& result, RoundStats& rs, bool redistribution) {
  const int k = static_cast<int>(members.size());
  const std::size_t uk = static_cast<std::size_t>(k);
  const int t_piece = tag(cfg, round, tag_kind), t_body = t_piece + 1;
  // Directory slots (modeled transport): what I send to member j is slot
  // base + j of mine; what member j sends me is slot base + me of its.
  const std::size_t base = slot_base_.empty() ? 0 : slot_base_[2 * static_cast<std::size_t>(round) + (redistribution ? 1 : 0)];
  if (base == kNoSlots) throw Error("exchange: a redistribution where the configuration does not balance (no directory slots)");
  const std::uint32_t wire_round = static_cast<std::uint32_t>(round);
  // Pieces of the current image to send (zero-copy views).
  pieces_.resize(uk);
  split(current, out_ranges.data(), uk, pieces_.data());
  const auto expected_from = [&](int j) { return j != me && !(skip_empty && in_ranges[static_cast<std::size_t>(j)].empty()); };
  const auto sending_to = [&](int j) { return j != me && !(skip_empty && out_ranges[static_cast<std::size_t>(j)].empty()); };

  // --- post every receive first
  const double t0 = now();
  inbox_.resize(uk);
  std::vector<std::size_t> cap(uk, 0), off(uk, 0);
  std::size_t total = 0;
  for (int j = 0; j < k; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    if (!expected_from(j)) continue;
    cap[uj] = modeled_ ? max_serialized_size<F>(in_ranges[uj].size())
                       : cfg.receive.template capacity<F>(in_ranges[uj].size());
    off[uj] = total;
    total += modeled_ ? 0 : (cap[uj] + 15) / 16 * 16;
  }
  unsigned char* rbuf = modeled_ ? nullptr : recv_.reserve(std::max<std::size_t>(total, 16));
  reqs_.assign(uk, T::null_request());
  int expected = 0;
  for (int j = 0; j < k; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    Inbox& in = inbox_[uj];
    in.state = 0;
    if (!expected_from(j)) continue;
    in.peer = members[uj];
    in.dir_slot = base + static_cast<std::size_t>(me);
    in.buf = modeled_ ? nullptr : rbuf + off[uj];
    in.overflow = modeled_ ? nullptr : overflow_at(uj);
    post_recv(in, cap[uj], t_piece);
    reqs_[uj] = in.req;
    ++expected;
  }
  // --- serialise and send, staggered: member me sends to me+1, me+2, ...
  std::vector<std::size_t> soff(uk, 0);
  std::size_t stotal = 0;
  if (!modeled_) {
    for (int j = 0; j < k; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      if (!sending_to(j)) continue;
      soff[uj] = stotal;
      stotal += (serialized_size(pieces_[uj].view()) + 15) / 16 * 16 + 64;  // + room for an announcement
    }
  }
  unsigned char* sbuf = modeled_ ? nullptr : send_.reserve(std::max<std::size_t>(stotal, 16));
  std::vector<Request> sreqs;
  sreqs.reserve(2 * uk);
  for (int i = 1; i < k; ++i) {
    const int j = (me + i) % k;
    const auto uj = static_cast<std::size_t>(j);
    if (!sending_to(j)) continue;
    send_piece(pieces_[uj].view(), members[uj], wire_round, t_piece, t_body,
               cfg.receive.template capacity<F>(out_ranges[uj].size()), base + uj, modeled_ ? nullptr : sbuf + soff[uj],
               cfg, sreqs, rs, redistribution, true);
  }
  const double t_sent = now();
  rs.send_s += t_sent - t0;
  mark(Phase::send, round, t0, t_sent);
  if (modeled_) {
    // The modeled payload's sends are copies (send_piece): only my own piece's index is read
    // again. Every rank of one process (the model engine, SMPI) waits with its round's pieces
    // in memory at the same time, so they go now, not at the end of the round.
    for (std::size_t j = 0; j < uk; ++j)
      if (j != static_cast<std::size_t>(me)) pieces_[j].release_index();
    // The image the pieces were cut from: they own their runs, so its index is not read again.
    // Ours (a round's result, or the input handed over or encoded here); a view of the caller's
    // input, or of interlacing's copy, is left alone.
    EncodedImage<F>* cut = cur_ptr_ ? cur_ptr_ : &input_;
    if (!cut->runs().empty() && current_.runs == cut->runs().data() && current_.nruns == cut->runs().size()) {
      cut->release_index();
      current_ = cut->view();
    }
  }

  // --- receive, and combine as pieces arrive
  std::vector<EncodedView<F>> leaf(uk);
  std::vector<char> ready(uk, 0);
  leaf[static_cast<std::size_t>(me)] = pieces_[static_cast<std::size_t>(me)].view();
  ready[static_cast<std::size_t>(me)] = 1;
  double& waited = how == Combine::blend ? rs.wait_s : rs.redistribute_s;
  // Blend: a balanced binary tree over the k leaves keeps the order: node
  // [lo, hi) splits at mid = lo + ceil((hi - lo) / 2); a node is composited
  // as soon as both children are.
  struct Node {
    int left, right, parent;  // children: >= 0 node index, < 0: -(leaf + 1)
    bool done;                // its image: `result` for the root, tree_[id] below it
  };
  std::vector<Node> nodes;
  std::vector<int> leaf_parent(uk, -1);
  if (how == Combine::blend) {
    std::function<int(int, int, int)> build = [&](int lo, int hi, int parent) -> int {
      if (hi - lo == 1) return -(lo + 1);
      const int id = static_cast<int>(nodes.size());
      nodes.push_back({0, 0, parent, false});
      const int mid = lo + (hi - lo + 1) / 2;
      const int l = build(lo, mid, id);
      const int r = build(mid, hi, id);
      nodes[static_cast<std::size_t>(id)].left = l;
      nodes[static_cast<std::size_t>(id)].right = r;
      if (l < 0) leaf_parent[static_cast<std::size_t>(-l - 1)] = id;
      if (r < 0) leaf_parent[static_cast<std::size_t>(-r - 1)] = id;
      return id;
    };
    nodes.reserve(uk - 1);
    build(0, k, -1);
    while (tree_.size() < nodes.size()) tree_.push_back(std::make_unique<EncodedImage<F>>(alloc_));
  }
  auto child = [&](int c, EncodedView<F>& out) -> bool {
    if (c < 0) {
      out = leaf[static_cast<std::size_t>(-c - 1)];
      return ready[static_cast<std::size_t>(-c - 1)] != 0;
    }
    if (!nodes[static_cast<std::size_t>(c)].done) return false;
    out = tree_[static_cast<std::size_t>(c)]->view();  // (a child is never the root)
    return true;
  };
  // Composites every node that leaf j completes, up the tree.
  auto settle = [&](int j) {
    for (int id = leaf_parent[static_cast<std::size_t>(j)]; id >= 0;) {
      Node& n = nodes[static_cast<std::size_t>(id)];
      EncodedView<F> a, b;
      if (n.done || !child(n.left, a) || !child(n.right, b)) return;
      EncodedImage<F>& dst = n.parent < 0 ? result : *tree_[static_cast<std::size_t>(id)];
      const double c0 = now();
      const CompositeStats cs = composite(a, b, dst, cfg.payload);
      charge_composite(cs, cfg);
      const double c1 = now();
      rs.compute_s += c1 - c0;
      mark(Phase::composite, round, c0, c1);
      rs.blended += cs.blended;
      rs.copied += cs.copied;
      n.done = true;
      if (modeled_) {  // the children are not read again: their indices go now (see above)
        for (const int c : {n.left, n.right}) {
          if (c >= 0) {
            tree_[static_cast<std::size_t>(c)]->release_index();
          } else if (const auto uj = static_cast<std::size_t>(-c - 1); uj == static_cast<std::size_t>(me)) {
            pieces_[uj].release_index();
          } else if (inbox_[uj].state == 3) {
            release_piece(inbox_[uj]);
          }
        }
      }
      id = n.parent;
    }
  };
  if (how == Combine::blend) settle(me);
  // Receive: each piece as it arrives (an announced one takes two completions).
  for (int got = 0; got < expected;) {
    int idx = T::undefined;
    Status st;
    const double w0 = now();
    co_await t_->wait_any(k, reqs_.data(), &idx, &st, cfg.wait_sleep_us);
    const double w1 = now();
    waited += w1 - w0;
    mark(how == Combine::blend ? Phase::wait : Phase::redistribute, round, w0, w1);
    if (idx == T::undefined) throw Error("exchange: no pending receive left but pieces missing");
    const auto uj = static_cast<std::size_t>(idx);
    WireExpect ex;
    ex.check_size = ex.check_extent = ex.check_round = true;
    ex.size = current.size;
    ex.extent = in_ranges[uj];
    ex.round = wire_round;
    Inbox& in = inbox_[uj];
    const bool done = complete_recv(in, st, ex, t_body, cfg, leaf[uj], rs);
    reqs_[uj] = in.state == 2 ? in.req : T::null_request();
    if (!done) continue;
    ready[uj] = 1;
    ++got;
    if (how == Combine::blend) settle(idx);
  }
  if (how == Combine::blend) {
    if (!nodes[0].done) throw Error("exchange: the composite tree did not complete");
  } else {
    // Redistribution: the parts are disjoint and ascend in member order;
    // join them once all are in.
    std::vector<EncodedView<F>> parts;
    for (int j = 0; j < k; ++j)
      if (ready[static_cast<std::size_t>(j)]) parts.push_back(leaf[static_cast<std::size_t>(j)]);
    const double c0 = now();
    concatenate(parts, result, cfg.payload);
    std::uint64_t moved = 0;
    for (const auto& pv : parts) moved += pv.npixels;
    charge(cfg.costs.copy_seconds(static_cast<double>(moved)), cfg);
    const double c1 = now();
    rs.redistribute_s += c1 - c0;
    mark(Phase::redistribute, round, c0, c1);
  }
  if (modeled_)  // every received piece is composited into `result`: no view into them is left
    for (int j = 0; j < k; ++j)
      if (expected_from(j) && inbox_[static_cast<std::size_t>(j)].state == 3) release_piece(inbox_[static_cast<std::size_t>(j)]);
  const double w0 = now();
  if (!sreqs.empty()) co_await t_->wait_all(static_cast<int>(sreqs.size()), sreqs.data(), cfg.wait_sleep_us);
  const double w1 = now();
  waited += w1 - w0;
  mark(how == Combine::blend ? Phase::wait : Phase::redistribute, round, w0, w1);
  if (cfg.payload == PayloadWork::index_only) {
    // The round's pieces and inner tree nodes are done with (the result holds the round's
    // image). With real pixels they are kept for the next round to reuse; the modeled payload
    // frees their indices, since there every rank may live in one process (SMPI, the model
    // engine), where every rank's kept buffers add up between its rounds.
    std::vector<SubImage<F>>().swap(pieces_);
    for (std::size_t i = 0; i < nodes.size(); ++i)
      if (nodes[i].parent >= 0) tree_[i]->release_index();
  }
}

template <class F, class T>
Task<void> BasicCompositor<F, T>::compose_task(T& tr, const EncodedView<F>& image, const std::vector<Box>& boxes,
                                               const VisibilityOrder& order, const ComposeConfig& cfg) {
  t_ = &tr;
  const double t_start = now();
  const int p = tr.size(), rank = tr.rank();
  p_ = p;
  stats_ = RankStats{};
  stats_.rank = rank;
  rank_ = rank;
  record_ = cfg.record_events;
  // The schedule is deterministic on every rank, so a bad k list fails
  // identically everywhere (before any communication).
  const Schedule s = make_schedule(cfg, p, image.size);
  stats_.ks = s.ks();
  begin_transport(s, cfg, p, rank, image.size);
  std::uint64_t shared_addrs[2] = {0, 0};
  if (modeled_ && rank == 0) {
    shared_addrs[0] = reinterpret_cast<std::uint64_t>(dir_owned_.data());
    shared_addrs[1] = reinterpret_cast<std::uint64_t>(owned_shared_buf_);
  }
  co_await validate_inputs(image, boxes, order, cfg, p, rank, shared_addrs);
  if (modeled_) {
    dir_ = reinterpret_cast<DirEntry*>(shared_addrs[0]);
    shared_buf_ = reinterpret_cast<void*>(shared_addrs[1]);
  }
  stats_.validate_s = now() - t_start;
  mark(Phase::validate, -1, t_start, t_start + stats_.validate_s);
  const ImageSize size = image.size;
  const int v = order.position_of(rank);
  stats_.position = v;
  stats_.participant = s.participates(v);

  // --- balancing decision
  bool balance = false;
  const double threshold = cfg.lb_threshold >= 0 ? cfg.lb_threshold : cfg.table ? cfg.table->lb_threshold_L : 0.5;
  const bool may_balance = cfg.may_balance(p);
  // Interlacing (balance off) measures L too: what it does to the load.
  if ((may_balance || cfg.interlace.on()) && s.rounds() > 0) {
    const double t0 = now();
    stats_.L = co_await measure_L(s, order, boxes, size, cfg, v);
    stats_.L_s = now() - t0;
    mark(Phase::measure_L, -1, t0, t0 + stats_.L_s);
    balance = may_balance &&
              (cfg.balance == BalancePolicy::on || auto_balance(p, stats_.L, threshold, cfg.lb_max_procs));
  }
  stats_.balanced = balance;
  if (balance) {
    const double t0 = now();
    co_await gather_boxes(boxes, p);
    stats_.gather_boxes_s = now() - t0;
    mark(Phase::gather_boxes, -1, t0, t0 + stats_.gather_boxes_s);
  }

  // The first round (or the fold) reads the caller's input in place, or
  // with interlacing its permuted copy.
  current_ = image;
  cur_ptr_ = nullptr;
  const RowInterlace il = cfg.interlace.on() ? make_row_interlace(cfg.interlace, s, size) : RowInterlace(1, 1, 1);
  // With the identity (blocks of about H / q rows or more) nothing moves.
  const bool interlaced = cfg.interlace.on() && !il.identity();
  if (interlaced) {  // folded positions too: the fold moves interlaced images
    const double t0 = now();
    {
      // Transient (O(H / B) small indices), freed before the next simcall
      // under SMPI, where every rank's persistent buffers add up.
      std::vector<SubImage<F>> blocks;
      interlace_image(image, il, interlaced_, cfg.payload, blocks);
    }
    charge(cfg.costs.copy_seconds(static_cast<double>(image.npixels)), cfg);
    current_ = interlaced_.view();
    stats_.interlace_s = now() - t0;
  }

  // --- fold
  if (s.fold().folded_pairs() > 0) {
    const double t0 = now();
    co_await fold(s, order, cfg, v);
    stats_.fold_s = now() - t0;
    mark(Phase::fold, -1, t0, t0 + stats_.fold_s);
  }
  if (!s.participates(v)) {  // folded away: fold() left an empty image
    stats_.rounds.assign(static_cast<std::size_t>(s.rounds()), RoundStats{});  // same shape on every rank
    for (int r = 0; r < s.rounds(); ++r) stats_.rounds[static_cast<std::size_t>(r)].k = s.k(r);
    stats_.final_piece = PixelRange{0, 0};
    stats_.total_s = now() - t_start;
    co_return;
  }
  const int u = s.fold().participant_of(v);

  // --- rounds
  PixelRange region = full_range(size);
  // A rank's own union rectangles of the blocks' boxes (O(p) of them for the global partition)
  // are made and dropped before the next co_await: a rank that keeps them while it waits keeps
  // them while every other rank waits too (under SMPI every rank is in one process: O(p^2); 14 GB
  // at jaguar 8,192 in the model engine before it shared them). With gathers shared by every
  // rank (the model engine), partitions and the frame's block unions are memoized in the gathered
  // boxes (detail::PartitionMemo): made once for all ranks, where every rank's global partition
  // alone was O(p) work a rank, O(p^2) in one process.
  auto partition_of_blocks = [&](int first, int end, int step, const PixelRange& within, int parts) {
    detail::PartitionMemo* memo = nullptr;
    const detail::PartitionMemo::Key key{first, end, step, parts, within.begin, within.end};
    if (gathered_->shared) {
      if (!gathered_->derived) gathered_->derived = std::make_shared<detail::PartitionMemo>();
      memo = static_cast<detail::PartitionMemo*>(gathered_->derived.get());
      if (const auto it = memo->partitions.find(key); it != memo->partitions.end()) return it->second;
    }
    std::vector<Box> group_boxes;
    const std::vector<Box>* input = &group_boxes;
    if (memo && first == 0 && end == s.participants()) {
      const auto [it, fresh] = memo->unions.try_emplace(step);
      if (fresh)
        for (int b = first; b < end; b += step) block_union(s, order, b, step, it->second);
      input = &it->second;
    } else {
      for (int b = first; b < end; b += step) block_union(s, order, b, step, group_boxes);
    }
    std::vector<Box>().swap(scratch_boxes_);
    Partition part = partition_rows(*input, size, within, parts);
    if (memo) memo->partitions.emplace(key, part);
    return part;
  };
  std::vector<PixelRange> ranges, in_ranges;
  std::vector<int> members;
  for (int r = 0; r < s.rounds(); ++r) {
    RoundStats rs;
    const int k = s.k(r);
    const int me = s.index_in_group(v, r);
    rs.k = k;
    rs.region = region;
    members.resize(static_cast<std::size_t>(k));
    for (int j = 0; j < k; ++j) members[static_cast<std::size_t>(j)] = order.rank_at(s.group_member(v, r, j));
    ranges.resize(static_cast<std::size_t>(k));
    if (balance) {
      // Local partition of the region by the work of this round: member j
      // holds the composite of its block of s_r participants, which covers
      // the union of the block's boxes.
      const int stride = s.stride(r);
      const int span = stride * k;
      const Partition part = partition_of_blocks(u - (u % span), u - (u % span) + span, stride, region, k);
      ranges = part.parts;
      rs.predicted_imbalance = part.imbalance;
    } else {
      for (int j = 0; j < k; ++j) ranges[static_cast<std::size_t>(j)] = s.piece(v, r, j, size);
    }
    // Everyone in the group receives its own piece from each member.
    in_ranges.assign(static_cast<std::size_t>(k), ranges[static_cast<std::size_t>(me)]);
    EncodedImage<F>& out = spare();
    co_await exchange(members, me, ranges, in_ranges, current_, r, 0, false, Combine::blend, cfg, out, rs, false);
    hold(out);
    rs.piece = ranges[static_cast<std::size_t>(me)];
    rs.work = rs.blended + rs.copied;
    region = rs.piece;
    if (balance && r + 1 < s.rounds()) {
      // Global partition of the group's region, the same in every group
      // that holds it: by the work of the next round, where every block of
      // s_{r+1} participants (all of them, each the union of its boxes)
      // meets in the region.
      const int next_stride = s.stride(r + 1);
      const int q = s.participants();
      const Partition global = partition_of_blocks(0, q, next_stride, rs.region, k);
      // Member me holds ranges[me] (local); it must end up with global[me].
      std::vector<PixelRange> send_ranges(static_cast<std::size_t>(k)), recv_ranges(static_cast<std::size_t>(k));
      auto inter = [](const PixelRange& a, const PixelRange& b) {
        const std::uint64_t lo = std::max(a.begin, b.begin), hi = std::min(a.end, b.end);
        return lo < hi ? PixelRange{lo, hi} : PixelRange{hi, hi};
      };
      const PixelRange mine_local = ranges[static_cast<std::size_t>(me)];
      const PixelRange mine_global = global.parts[static_cast<std::size_t>(me)];
      for (int j = 0; j < k; ++j) {
        send_ranges[static_cast<std::size_t>(j)] = inter(mine_local, global.parts[static_cast<std::size_t>(j)]);
        recv_ranges[static_cast<std::size_t>(j)] = inter(ranges[static_cast<std::size_t>(j)], mine_global);
      }
      // send_ranges[me] is what stays. split() needs ascending ranges inside
      // the extent: nonempty ones are (global parts ascend); empty ones are
      // placed at the previous range's end.
      std::uint64_t at = mine_local.begin;
      for (auto& sr : send_ranges) {
        if (sr.empty()) sr = PixelRange{at, at};
        at = sr.end;
      }
      EncodedImage<F>& out2 = spare();
      co_await exchange(members, me, send_ranges, recv_ranges, current_, r, 2, true, Combine::concat, cfg, out2, rs,
                        true);
      hold(out2);
      region = mine_global;
      if (cur_ptr_->extent() != region)
        throw Error("redistribution produced extent " + to_string(cur_ptr_->extent()) + ", expected " +
                    to_string(region));
    }
    stats_.rounds.push_back(rs);
  }
  if (!cur_ptr_) {  // no rounds (one rank): the result is the input (interlaced, when interlacing)
    cur_.assign(current_, cfg.payload);
    hold(cur_);
  }
  if (interlaced) {
    RoundStats none;
    co_await restore(s, order, cfg, il, v, stats_.rounds.empty() ? none : stats_.rounds.back());
  }
  stats_.final_piece = cur_ptr_->extent();
  stats_.total_s = now() - t_start;
}

}  // namespace radixk
