#pragma once
// A wake-up signal between threads without locks: a counter plus a Linux futex, so a
// producer (the servo thread, the socket's I/O thread) can wake a sleeping consumer (the
// channel thread) and the consumer can sleep with a timeout.
//
// Usage (consumer):  auto t = bell.token(); if (no work) bell.wait(t, timeout);
// A ring() after token() makes wait() return at once, so no wake-up is ever lost.
// Real-time safety: ring() is lock-free and never blocks; it makes one futex syscall only
// when a consumer is actually asleep.

#include <atomic>
#include <cstdint>

#include "telementor/hrtc/clock.hpp"

namespace telementor::link {

class Doorbell {
 public:
  /// Producer side: any thread. noexcept, lock-free.
  void ring() noexcept;
  /// Consumer side: the value to pass to wait().
  [[nodiscard]] std::uint32_t token() const noexcept { return count_.load(std::memory_order_seq_cst); }
  /// Sleeps until ring() is called after `token` was taken, or `timeout` passes (≤ 0: returns).
  void wait(std::uint32_t token, Nanos timeout) noexcept;

 private:
  std::atomic<std::uint32_t> count_{0};
  std::atomic<std::uint32_t> sleepers_{0};
};

}  // namespace telementor::link
