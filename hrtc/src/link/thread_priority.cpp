#include "telementor/hrtc/thread_priority.hpp"

#include <pthread.h>
#include <sched.h>

#include <cstring>

namespace telementor::link {

std::string set_realtime_priority(std::thread& thread, int priority) {
  if (priority <= 0) return {};
  if (priority > 99) return "SCHED_FIFO priority must be 1..99, got " + std::to_string(priority);
  sched_param sp{};
  sp.sched_priority = priority;
  const int rc = pthread_setschedparam(thread.native_handle(), SCHED_FIFO, &sp);
  return rc == 0 ? std::string{} : "SCHED_FIFO " + std::to_string(priority) + ": " + std::strerror(rc);
}

}  // namespace telementor::link
