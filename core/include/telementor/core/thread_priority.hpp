#pragma once
// Optional real-time scheduling for the link's threads (channel thread, socket I/O thread).
// Setup-time only. Refusal (no CAP_SYS_NICE, containers) is reported, never fatal: the link
// then runs at normal priority and its timing figures show it.

#include <string>
#include <thread>

namespace telementor::core {

/// Puts `thread` under SCHED_FIFO at `priority` (1..99); 0 does nothing and returns "".
/// Returns "" on success or when skipped, else the OS's reason.
[[nodiscard]] std::string set_realtime_priority(std::thread& thread, int priority);
/// The same for the calling thread (e.g. a tool's main thread playing the servo).
[[nodiscard]] std::string set_this_thread_realtime_priority(int priority);

}  // namespace telementor::core
