#include "telementor/error.hpp"
#include "telementor/core/doorbell.hpp"

#include <linux/futex.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <ctime>
#include <system_error>

namespace telementor::core {

namespace {
// std::atomic::wait has no timeout in C++20; the futex underneath it does.
long futex(std::atomic<std::uint32_t>* addr, int op, std::uint32_t value, const timespec* timeout) noexcept {
  return ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(addr), op, value, timeout, nullptr, 0);
}
timespec to_timespec(Nanos d) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(d.count() / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(d.count() % 1'000'000'000);
  return ts;
}
}  // namespace

Doorbell::~Doorbell() {
  if (event_fd_ >= 0) ::close(event_fd_);
}

void Doorbell::watch(int fd) {
  if (event_fd_ < 0) {
    event_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (event_fd_ < 0) throw IoError("doorbell eventfd", std::error_code(errno, std::system_category()));
  }
  watched_fd_ = fd;
}

void Doorbell::ring() noexcept {
  count_.fetch_add(1, std::memory_order_seq_cst);
  if (sleepers_.load(std::memory_order_seq_cst) == 0) return;
  if (event_fd_ >= 0) {
    const std::uint64_t one = 1;
    (void)!::write(event_fd_, &one, sizeof one);  // a full counter (never here) is still readable
  } else {
    futex(&count_, FUTEX_WAKE_PRIVATE, INT_MAX, nullptr);
  }
}

void Doorbell::wait(std::uint32_t token, Nanos timeout) noexcept {
  if (timeout <= Nanos{0}) return;
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  if (count_.load(std::memory_order_seq_cst) == token) {
    const timespec ts = to_timespec(timeout);
    if (event_fd_ >= 0) {
      // A ring() between the check above and ppoll() has written the eventfd: not lost.
      pollfd fds[2] = {{event_fd_, POLLIN, 0}, {watched_fd_, POLLIN, 0}};
      if (::ppoll(fds, watched_fd_ >= 0 ? 2 : 1, &ts, nullptr) > 0 && (fds[0].revents & POLLIN) != 0) {
        std::uint64_t drained = 0;
        (void)!::read(event_fd_, &drained, sizeof drained);
      }
    } else {
      // Returns on a wake, a timeout, a signal or when the count already moved on: all fine.
      futex(&count_, FUTEX_WAIT_PRIVATE, token, &ts);
    }
  }
  sleepers_.fetch_sub(1, std::memory_order_seq_cst);
}

bool Doorbell::pending(std::uint32_t token) const noexcept {
  if (count_.load(std::memory_order_seq_cst) != token) return true;
  if (watched_fd_ < 0) return false;
  pollfd p{watched_fd_, POLLIN, 0};
  return ::poll(&p, 1, 0) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace telementor::core
