#pragma once
// The one real-time set-up of a thread: SCHED_FIFO priority, optional CPU affinity and
// mlockall, with what was asked, what was granted and the OS's reason for each refusal, and
// the policy that decides what a refusal means (libfranka's RealtimeConfig: kEnforce /
// kIgnore). The servo thread, the link's channel and socket threads and the tools all go
// through it. Setup-time only (not real-time code: it allocates and makes system calls).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>

namespace telementor::core {

/// What a refused real-time setting means.
enum class RealtimePolicy : std::uint8_t {
  best_effort,  ///< run on at normal priority; the refusal is reported (stats, timing figures show it)
  enforce,      ///< a refusal is an error at start (telementor::RealtimeError): no run without real time
};
/// "best_effort", "enforce".
[[nodiscard]] std::string_view to_string(RealtimePolicy p) noexcept;
/// Inverse of to_string; nullopt for anything else.
[[nodiscard]] std::optional<RealtimePolicy> parse_realtime_policy(std::string_view text) noexcept;

/// What a thread asks for.
struct RealtimeRequest {
  int priority = 0;          ///< SCHED_FIFO priority 1..99; 0 = leave the scheduling alone
  int cpu = -1;              ///< pin to this CPU; -1 = no affinity
  bool lock_memory = false;  ///< mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT): process-wide
};

/// One setting's outcome: asked for or not, granted or not, and the OS's error when refused.
struct RealtimeSetting {
  bool requested = false;
  bool granted = false;
  std::error_code error{};  ///< set when requested and refused
  [[nodiscard]] bool refused() const noexcept { return requested && !granted; }
};

/// What apply_realtime() asked for and got.
struct RealtimeResult {
  RealtimeRequest request{};
  RealtimeSetting sched_fifo{};
  RealtimeSetting affinity{};
  RealtimeSetting lock_memory{};

  /// Everything requested was granted (also true when nothing was requested).
  [[nodiscard]] bool granted() const noexcept {
    return !sched_fifo.refused() && !affinity.refused() && !lock_memory.refused();
  }
  /// What was granted: "SCHED_FIFO 80, cpu 1, mlockall"; "" when nothing.
  [[nodiscard]] std::string granted_text() const;
  /// What was refused and why: "SCHED_FIFO 80: Operation not permitted, mlockall: Cannot
  /// allocate memory"; "" when nothing was.
  [[nodiscard]] std::string refused_text() const;
};

/// Applies `request` to `thread` (or to the calling thread). Never throws for a refusal: each
/// one is in the result with the OS's error (a priority outside 0..99 is refused with EINVAL
/// without asking the OS).
[[nodiscard]] RealtimeResult apply_realtime(std::thread& thread, const RealtimeRequest& request);
[[nodiscard]] RealtimeResult apply_realtime_to_this_thread(const RealtimeRequest& request);

/// Applies `policy` to a result: under enforce, a refusal throws telementor::RealtimeError
/// "<who>: real-time set-up refused (realtime_policy enforce): <refused_text()>"; otherwise
/// nothing happens (the caller reports the result).
void enforce_policy(const RealtimeResult& result, RealtimePolicy policy, std::string_view who);

/// Puts `thread` under SCHED_FIFO at `priority` (1..99); 0 does nothing and returns "".
/// Returns "" on success or when skipped, else the reason ("SCHED_FIFO 80: Operation not
/// permitted"). Best effort: apply_realtime() with only a priority.
[[nodiscard]] std::string set_realtime_priority(std::thread& thread, int priority);
/// The same for the calling thread (e.g. a tool's main thread playing the servo).
[[nodiscard]] std::string set_this_thread_realtime_priority(int priority);

}  // namespace telementor::core
