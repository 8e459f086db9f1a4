// The configuration of one composite, validated at the boundary and passed
// explicitly (no global state). Pure C++: no MPI types here.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "radixk/interlace.hpp"
#include "radixk/ktable.hpp"
#include "radixk/rle.hpp"
#include "radixk/schedule.hpp"
#include "radixk/serialize.hpp"

namespace radixk {

enum class Algorithm { radixk, binary_swap, direct_send };
enum class BalancePolicy { off, on, automatic };

Algorithm parse_algorithm(const std::string& s);
BalancePolicy parse_balance(const std::string& s);
std::string to_string(Algorithm a);
std::string to_string(BalancePolicy b);

/// k for Radix-k: "auto" (from a machine's table), a target, or a list.
struct KSpec {
  enum class Kind { automatic, target, list } kind = Kind::target;
  int target = 8;
  std::vector<int> list;
  /// "auto", "8" or "8,4,2". Throws Error naming the text otherwise.
  static KSpec parse(const std::string& s);
  std::string to_string() const;
};

/// How large each posted receive is. A piece that does not fit is sent as a
/// 48-byte announcement followed by the piece itself (one extra message).
struct ReceivePolicy {
  enum class Kind {
    worst_case,  ///< room for any piece: never an extra message; memory ~1.25x the raster of the region
    bounded      ///< at most `max_bytes` per receive: memory bounded, an extra message for larger pieces
  } kind = Kind::worst_case;
  std::size_t max_bytes = 0;
  /// Capacity both sides compute for a piece of `extent_pixels` pixels.
  template <class F>
  std::size_t capacity(std::uint64_t extent_pixels) const;
};

/// Per-kernel costs in seconds, for a simulator that charges compute time
/// explicitly (under SMPI with smpi/simulate-computation:no). All zero and no
/// charge function on a real machine: real time is measured, not charged.
/// The memory side of a kernel call (docs/cost_model.md): bytes each kernel reads plus writes
/// per unit, and the bandwidth one rank gets. A call's time is
///   max(compute seconds, bytes / bandwidth(bytes)),
/// where bandwidth(bytes) is the first cache level whose rank share holds the call's bytes,
/// else memory_bandwidth (the node's sustained bandwidth shared by its ranks). All zero: no
/// memory model, a call costs its compute seconds.
struct MemoryCosts {
  double blend_bytes = 0;      ///< per blended pixel (rgba32f: two 16-byte inputs read, one written: 48)
  double copy_bytes = 0;       ///< per copied pixel (read one, write one)
  double encode_bytes = 0;     ///< per box pixel encoded (raster read, encoded pixel written)
  double serialize_bytes = 0;  ///< per message byte (read and written once each: 2)
  struct Cache {
    double bytes = 0;      ///< this rank's share of the level
    double bandwidth = 0;  ///< B/s one core gets from it
  };
  static constexpr int kMaxCaches = 4;
  Cache cache[kMaxCaches];  ///< smallest first; bytes 0 ends the list
  double memory_bandwidth = 0;  ///< B/s this rank gets from node memory; 0: no memory model

  /// The bandwidth a call moving `bytes` gets (0 without a memory model).
  double bandwidth_for(double bytes) const {
    for (const Cache& c : cache) {
      if (c.bytes <= 0) break;
      if (bytes <= c.bytes) return c.bandwidth;
    }
    return memory_bandwidth;
  }
  /// A kernel call's time: the larger of its compute part and its memory part.
  double seconds(double compute_s, double bytes) const {
    const double bw = memory_bandwidth > 0 && bytes > 0 ? bandwidth_for(bytes) : 0;
    if (!(bw > 0)) return compute_s;
    const double memory_s = bytes / bw;
    return memory_s > compute_s ? memory_s : compute_s;
  }
};

struct ComputeCosts {
  double per_blend = 0;    ///< per pixel composited (nonempty in both inputs)
  double per_copy = 0;     ///< per pixel copied (nonempty in one input)
  double per_step = 0;     ///< per index merge step
  double per_encode = 0;   ///< per pixel read by the encoder
  double per_byte = 0;     ///< per byte serialised (packing a message)
  double per_message = 0;  ///< software overhead of posting one message
  MemoryCosts memory;      ///< the memory part (all zero: compute only)

  /// Time of a composite call (blended and copied pixels, merge steps).
  double composite_seconds(double blended, double copied, double steps) const {
    return memory.seconds(blended * per_blend + copied * per_copy + steps * per_step,
                          blended * memory.blend_bytes + copied * memory.copy_bytes);
  }
  double encode_seconds(double pixels) const {
    return memory.seconds(pixels * per_encode, pixels * memory.encode_bytes);
  }
  /// Packing a message of `bytes` (the per-message overhead is CPU only).
  double serialize_seconds(double bytes) const {
    return memory.seconds(bytes * per_byte, bytes * memory.serialize_bytes) + per_message;
  }
  /// Joining `pixels` copied pixels (redistribution).
  double copy_seconds(double pixels) const {
    return memory.seconds(pixels * per_copy, pixels * memory.copy_bytes);
  }
};
using ChargeFn = void (*)(double seconds, void* ctx);

struct ComposeConfig {
  Algorithm algorithm = Algorithm::radixk;
  KSpec k;
  /// Needed when k is automatic, or balance is automatic (its threshold).
  const KTable* table = nullptr;
  BalancePolicy balance = BalancePolicy::off;
  /// Policy automatic: balance iff p <= lb_max_procs and L > threshold.
  /// Negative: the table's threshold when a table is given, else 0.5.
  double lb_threshold = -1;
  int lb_max_procs = 512;
  /// Whether a frame on p ranks may balance (on, or automatic within lb_max_procs): it then
  /// measures L and, balancing, gathers every rank's boxes.
  bool may_balance(int p) const {
    return balance == BalancePolicy::on || (balance == BalancePolicy::automatic && p <= lb_max_procs);
  }
  PayloadWork payload = PayloadWork::pixels;
  /// Row interlacing (interlace.hpp): none, or blocks of B rows permuted
  /// before the rounds and restored after them. Needs balance off.
  Interlace interlace;
  ReceivePolicy receive;
  /// Tags used are [tag_base, tag_base + 4 * (rounds + 2)).
  int tag_base = 4000;
  ComputeCosts costs;
  /// How a rank waits for messages. 0: in MPI_Waitany / MPI_Waitall (Open
  /// MPI polls there, spinning or yielding, see docs/vs-icet.md). > 0: polls
  /// with MPI_Testany / MPI_Testall and sleeps this many microseconds between
  /// polls, leaving the CPU to ranks that have work when there are more
  /// ranks than cores. Real MPI only: under SMPI a sleep is not simulated.
  int wait_sleep_us = 0;
  /// Record every phase interval of this rank (RankStats::events), for timelines.
  bool record_events = false;
  ChargeFn charge = nullptr;
  void* charge_ctx = nullptr;

  /// Throws Error for inconsistent settings (auto k without a table, ...).
  void validate() const;
  std::string to_string() const;
};

/// The k list a configuration gives for p ranks and an image size (the
/// schedule before any fold). Throws Error when an explicit list does not
/// factor p.
Schedule make_schedule(const ComposeConfig& cfg, int p, const ImageSize& size);

template <class F>
std::size_t ReceivePolicy::capacity(std::uint64_t extent_pixels) const {
  const std::size_t worst = max_serialized_size<F>(extent_pixels);
  if (kind == Kind::worst_case) return worst;
  return std::min(worst, std::max<std::size_t>(max_bytes, kWireHeaderBytes));
}

}  // namespace radixk
