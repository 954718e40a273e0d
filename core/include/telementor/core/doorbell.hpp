#pragma once
// A wake-up signal between threads without locks: a counter plus a Linux futex, so a
// producer (the servo thread, the socket's I/O thread) can wake a sleeping consumer (the
// channel thread) and the consumer can sleep with a timeout.
//
// Usage (consumer):  auto t = bell.token(); if (no work) bell.wait(t, timeout);
// A ring() after token() makes wait() return at once, so no wake-up is ever lost.
//
// watch(fd) (setup time) makes wait() also return when `fd` becomes readable: the consumer
// then sleeps in ppoll() on the fd and an eventfd instead of the futex, so a socket read by
// the consumer itself wakes it straight from the kernel, with no thread in between.
//
// Real-time safety: ring() is lock-free and never blocks; it makes one syscall (futex wake,
// or an eventfd write when watching) only when a consumer is actually asleep.

#include <atomic>
#include <cstdint>

#include "telementor/core/clock.hpp"

namespace telementor::core {

class Doorbell {
 public:
  Doorbell() = default;
  ~Doorbell();
  Doorbell(const Doorbell&) = delete;
  Doorbell& operator=(const Doorbell&) = delete;

  /// Setup time, before any wait(): wait() also returns when `fd` is readable. Throws
  /// std::system_error if no eventfd can be made. Call at most once.
  void watch(int fd);

  /// Producer side: any thread. noexcept, lock-free.
  void ring() noexcept;
  /// Consumer side: the value to pass to wait().
  [[nodiscard]] std::uint32_t token() const noexcept { return count_.load(std::memory_order_seq_cst); }
  /// Sleeps until ring() is called after `token` was taken, the watched fd is readable, or
  /// `timeout` passes (≤ 0: returns).
  void wait(std::uint32_t token, Nanos timeout) noexcept;
  /// Without sleeping: rung since `token`, or the watched fd readable (one poll() syscall
  /// when watching). For a consumer that polls instead of sleeping.
  [[nodiscard]] bool pending(std::uint32_t token) const noexcept;

 private:
  std::atomic<std::uint32_t> count_{0};
  std::atomic<std::uint32_t> sleepers_{0};
  int watched_fd_ = -1;
  int event_fd_ = -1;
};

}  // namespace telementor::core
