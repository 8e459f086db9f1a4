// radixk::models::FlatMap: an open-addressing hash map (linear probing, one array of slots, no
// allocation per entry) for the model engine's per-message tables: message channels and the
// route of each node pair, millions of entries at 32K ranks where std::unordered_map spends a
// malloc and a pointer chase per entry. Erase leaves a tombstone; the table is rebuilt (in
// place of the tombstones) when entries and tombstones fill 70% of it. No iteration (so nothing
// can depend on an order). Keys and values are copied; K needs ==, H a good 64-bit mix.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

namespace radixk::models {

template <class K, class V, class H>
class FlatMap {
public:
  explicit FlatMap(std::size_t capacity = 16) { rebuild(capacity); }

  std::size_t size() const { return size_; }

  /// The value of key k, or nullptr.
  V* find(const K& k) {
    for (std::size_t i = home(k);; i = (i + 1) & mask_) {
      if (state_[i] == kEmpty) return nullptr;
      if (state_[i] == kFull && slots_[i].key == k) return &slots_[i].value;
    }
  }
  /// Inserts (k, v) unless k is there; returns its value and whether it was inserted.
  std::pair<V*, bool> try_emplace(const K& k, const V& v) {
    if (V* there = find(k)) return {there, false};
    if (10 * (size_ + tombs_ + 1) > 7 * state_.size())  // full: grow, or just drop the tombstones
      rebuild(10 * (size_ + 1) > 3 * state_.size() ? 2 * state_.size() : state_.size());
    std::size_t i = home(k);
    while (state_[i] == kFull) i = (i + 1) & mask_;
    if (state_[i] == kTomb) --tombs_;
    state_[i] = kFull;
    slots_[i] = {k, v};
    ++size_;
    return {&slots_[i].value, true};
  }
  /// Removes the entry whose value `at` points to (from find or try_emplace, no insert since).
  void erase(V* at) {
    const Slot* slot = reinterpret_cast<const Slot*>(reinterpret_cast<const char*>(at) - offsetof(Slot, value));
    const auto i = static_cast<std::size_t>(slot - slots_.data());
    if (i >= slots_.size() || state_[i] != kFull) throw std::logic_error("FlatMap::erase: not an entry");
    state_[i] = kTomb;
    ++tombs_;
    --size_;
  }

private:
  struct Slot {
    K key;
    V value;
  };
  static constexpr std::uint8_t kEmpty = 0, kFull = 1, kTomb = 2;
  std::size_t home(const K& k) const { return static_cast<std::size_t>(H{}(k)) & mask_; }
  void rebuild(std::size_t capacity) {
    std::size_t n = 16;
    while (n < capacity) n *= 2;
    std::vector<Slot> old_slots(n);
    std::vector<std::uint8_t> old_state(n, kEmpty);
    old_slots.swap(slots_);
    old_state.swap(state_);
    mask_ = n - 1;
    tombs_ = 0;
    for (std::size_t j = 0; j < old_state.size(); ++j) {
      if (old_state[j] != kFull) continue;
      std::size_t i = home(old_slots[j].key);
      while (state_[i] == kFull) i = (i + 1) & mask_;
      state_[i] = kFull;
      slots_[i] = old_slots[j];
    }
  }
  std::vector<Slot> slots_;
  std::vector<std::uint8_t> state_;
  std::size_t mask_ = 0, size_ = 0, tombs_ = 0;
};

}  // namespace radixk::models
