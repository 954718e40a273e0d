#include "telementor/core/thread_priority.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>

#include "telementor/error.hpp"

namespace telementor::core {

namespace {

std::error_code os_error(int e) { return {e, std::generic_category()}; }

RealtimeResult apply(pthread_t thread, const RealtimeRequest& request) {
  RealtimeResult r;
  r.request = request;
  if (request.priority != 0) {
    r.sched_fifo.requested = true;
    int rc = EINVAL;
    if (request.priority >= 1 && request.priority <= 99) {
      sched_param sp{};
      sp.sched_priority = request.priority;
      rc = pthread_setschedparam(thread, SCHED_FIFO, &sp);
    }
    r.sched_fifo.granted = rc == 0;
    if (rc != 0) r.sched_fifo.error = os_error(rc);
  }
  if (request.cpu >= 0) {
    r.affinity.requested = true;
    int rc = EINVAL;
    if (request.cpu < CPU_SETSIZE) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<std::size_t>(request.cpu), &set);
      rc = pthread_setaffinity_np(thread, sizeof(set), &set);
    }
    r.affinity.granted = rc == 0;
    if (rc != 0) r.affinity.error = os_error(rc);
  }
  if (request.lock_memory) {
    r.lock_memory.requested = true;
    // MCL_ONFAULT: lock pages as they are touched instead of populating every future
    // mapping at once. Without it each new thread stack and malloc arena was faulted in
    // whole, and with the haptic link's threads running the servo thread stalled for
    // seconds (seen as 16 ticks in 13 s under SCHED_FIFO).
#ifdef MCL_ONFAULT
    const int flags = MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT;
#else
    const int flags = MCL_CURRENT | MCL_FUTURE;
#endif
    r.lock_memory.granted = mlockall(flags) == 0;
    if (!r.lock_memory.granted) r.lock_memory.error = os_error(errno);
  }
  return r;
}

void append_item(std::string& list, const std::string& item) {
  if (!list.empty()) list.append(", ");
  list.append(item);
}

}  // namespace

std::string_view to_string(RealtimePolicy p) noexcept {
  switch (p) {
    case RealtimePolicy::best_effort: return "best_effort";
    case RealtimePolicy::enforce: return "enforce";
  }
  return "unknown";
}

std::optional<RealtimePolicy> parse_realtime_policy(std::string_view text) noexcept {
  for (const RealtimePolicy p : {RealtimePolicy::best_effort, RealtimePolicy::enforce})
    if (text == to_string(p)) return p;
  return std::nullopt;
}

std::string RealtimeResult::granted_text() const {
  std::string out;
  if (sched_fifo.granted) append_item(out, "SCHED_FIFO " + std::to_string(request.priority));
  if (affinity.granted) append_item(out, "cpu " + std::to_string(request.cpu));
  if (lock_memory.granted) append_item(out, "mlockall");
  return out;
}

std::string RealtimeResult::refused_text() const {
  std::string out;
  if (sched_fifo.refused())
    append_item(out, "SCHED_FIFO " + std::to_string(request.priority) + ": " + sched_fifo.error.message());
  if (affinity.refused()) append_item(out, "cpu " + std::to_string(request.cpu) + ": " + affinity.error.message());
  if (lock_memory.refused()) append_item(out, "mlockall: " + lock_memory.error.message());
  return out;
}

RealtimeResult apply_realtime(std::thread& thread, const RealtimeRequest& request) {
  return apply(thread.native_handle(), request);
}

RealtimeResult apply_realtime_to_this_thread(const RealtimeRequest& request) { return apply(pthread_self(), request); }

void enforce_policy(const RealtimeResult& result, RealtimePolicy policy, std::string_view who) {
  if (policy != RealtimePolicy::enforce || result.granted()) return;
  std::string what(who);
  what.append(": real-time set-up refused (realtime_policy enforce): ").append(result.refused_text());
  throw RealtimeError(what);
}

namespace {
std::string set_fifo(pthread_t thread, int priority) {
  if (priority <= 0) return {};
  if (priority > 99) return "SCHED_FIFO priority must be 1..99, got " + std::to_string(priority);
  return apply(thread, RealtimeRequest{.priority = priority}).refused_text();
}
}  // namespace

std::string set_realtime_priority(std::thread& thread, int priority) { return set_fifo(thread.native_handle(), priority); }

std::string set_this_thread_realtime_priority(int priority) { return set_fifo(pthread_self(), priority); }

}  // namespace telementor::core
