#include "telementor/core/thread_priority.hpp"

#include <pthread.h>
#include <sched.h>

#include <cstring>

namespace telementor::core {

namespace {
std::string set_fifo(pthread_t thread, int priority) {
  if (priority <= 0) return {};
  if (priority > 99) return "SCHED_FIFO priority must be 1..99, got " + std::to_string(priority);
  sched_param sp{};
  sp.sched_priority = priority;
  const int rc = pthread_setschedparam(thread, SCHED_FIFO, &sp);
  return rc == 0 ? std::string{} : "SCHED_FIFO " + std::to_string(priority) + ": " + std::strerror(rc);
}
}  // namespace

std::string set_realtime_priority(std::thread& thread, int priority) { return set_fifo(thread.native_handle(), priority); }

std::string set_this_thread_realtime_priority(int priority) { return set_fifo(pthread_self(), priority); }

}  // namespace telementor::core
