// radixk::models::ChunkedVector: a grow-only array in chunks of 2^Bits elements, for the model
// engine's per-message records (every message's flow, the requests pool): millions of them at
// 32K ranks. A std::vector that doubles holds the old and the new array at once while it copies,
// so its peak is twice its size (the last doubling of the flows' vector was 150 MB of intrepid
// 32,768's peak); chunks are never moved, so the peak is the size (plus one chunk), and a
// reference to an element stays valid as the array grows. Index access costs one more load
// (the chunk's address, from a small table that stays in cache).
#pragma once

#include <cstddef>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

namespace radixk::models {

template <class T, unsigned Bits = 14>
class ChunkedVector {
 public:
  static constexpr std::size_t kChunk = std::size_t{1} << Bits;

  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  T& operator[](std::size_t i) { return chunks_[i >> Bits][i & (kChunk - 1)]; }
  const T& operator[](std::size_t i) const { return chunks_[i >> Bits][i & (kChunk - 1)]; }

  /// Appends a copy of v; returns the new element.
  T& push_back(const T& v) { return emplace_back(v); }
  template <class... A>
  T& emplace_back(A&&... a) {
    if ((size_ >> Bits) == chunks_.size()) chunks_.push_back(std::make_unique<T[]>(kChunk));
    T& slot = (*this)[size_];
    slot = T(std::forward<A>(a)...);
    ++size_;
    return slot;
  }

  /// Frees chunk c (elements [c * kChunk, (c + 1) * kChunk)) while the rest stays: for records
  /// that are no longer read once done (the network model's finished flows). Its elements must
  /// not be accessed again; the indices of the others do not change, and the array keeps growing
  /// after it. A chunk not yet filled cannot be released (its free slots are still to be used).
  void release_chunk(std::size_t c) {
    if (c >= chunks_.size() || (c + 1) * kChunk > size_)
      throw std::out_of_range("ChunkedVector: release of a chunk that is not full");
    chunks_[c].reset();
  }
  /// Whether chunk c is held (it exists and was not released).
  bool holds_chunk(std::size_t c) const { return c < chunks_.size() && chunks_[c] != nullptr; }

  /// Empties it and frees every chunk.
  void clear() {
    chunks_.clear();
    size_ = 0;
  }

 private:
  std::vector<std::unique_ptr<T[]>> chunks_;
  std::size_t size_ = 0;
};

}  // namespace radixk::models
