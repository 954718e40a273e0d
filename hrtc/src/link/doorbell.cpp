#include "telementor/hrtc/doorbell.hpp"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <climits>
#include <ctime>

namespace telementor::link {

namespace {
// std::atomic::wait has no timeout in C++20; the futex underneath it does.
long futex(std::atomic<std::uint32_t>* addr, int op, std::uint32_t value, const timespec* timeout) noexcept {
  return ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(addr), op, value, timeout, nullptr, 0);
}
}  // namespace

void Doorbell::ring() noexcept {
  count_.fetch_add(1, std::memory_order_seq_cst);
  if (sleepers_.load(std::memory_order_seq_cst) != 0) futex(&count_, FUTEX_WAKE_PRIVATE, INT_MAX, nullptr);
}

void Doorbell::wait(std::uint32_t token, Nanos timeout) noexcept {
  if (timeout <= Nanos{0}) return;
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  if (count_.load(std::memory_order_seq_cst) == token) {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(timeout.count() / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(timeout.count() % 1'000'000'000);
    // Returns on a wake, a timeout, a signal or when the count already moved on: all fine.
    futex(&count_, FUTEX_WAIT_PRIVATE, token, &ts);
  }
  sleepers_.fetch_sub(1, std::memory_order_seq_cst);
}

}  // namespace telementor::link
