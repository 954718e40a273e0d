#pragma once
// Latest-value hand-over between one writer and one reader thread, lock-free and wait-free:
// three slots, the writer fills its back slot and swaps it into the middle; the reader swaps
// the middle into its front slot when something new is there. The reader always sees a
// complete, consistent value (never a torn one) and the writer never waits.

#include <array>
#include <atomic>
#include <cstdint>

namespace telementor::core {

template <class T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  explicit TripleBuffer(const T& initial) : slots_{initial, initial, initial} {}

  /// Writer: the slot to fill (its contents are a stale older value).
  [[nodiscard]] T& back() noexcept { return slots_[back_]; }
  /// Writer: makes back() the newest value. noexcept, wait-free.
  void publish() noexcept {
    const std::uint8_t old = middle_.exchange(static_cast<std::uint8_t>(back_ | kDirty), std::memory_order_acq_rel);
    back_ = static_cast<std::uint8_t>(old & kIndex);
  }

  /// Reader: takes the newest value if there is one; returns true if front() changed.
  bool update() noexcept {
    if ((middle_.load(std::memory_order_acquire) & kDirty) == 0) return false;
    const std::uint8_t old = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = static_cast<std::uint8_t>(old & kIndex);
    return true;
  }
  /// Reader: the value taken by the last update().
  [[nodiscard]] const T& front() const noexcept { return slots_[front_]; }

 private:
  static constexpr std::uint8_t kIndex = 3, kDirty = 4;
  std::array<T, 3> slots_{};
  std::uint8_t back_ = 0;                // writer's
  std::atomic<std::uint8_t> middle_{1};  // shared: index | dirty
  std::uint8_t front_ = 2;               // reader's
};

}  // namespace telementor::core
