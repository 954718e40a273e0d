#pragma once
// The host baseline: what this machine itself can do at the servo rate, measured beside the
// servo in the same run, so the servo's timing is judged against its host and not against
// an absolute figure a VM cannot meet.
//
// HostBaseline runs a bare thread at the servo's SCHED_FIFO priority and CPU affinity that
// does nothing but sleep to absolute deadlines (clock_nanosleep, CLOCK_MONOTONIC,
// TIMER_ABSTIME) and record its wake-ups in a ServoTiming. With a window it runs only in
// alternate windows ("on" from the epoch for one window, "off" for the next, ...), and the
// servo's timing split by the same windows (ServoThread::split_timing_by) shows whether the
// baseline perturbs the servo: the servo's period with and without it, in one run.
//
// judge_host() turns a baseline's figures and the host's counters (hypervisor steal time,
// cgroup CPU-quota throttling) into one line: whether this host can hold the rate
// (p99.9 of the period under 1.5 periods) and, if not, why. Setup and reporting code; the
// baseline thread itself is real-time safe (no allocation, no locks after start()).

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/core/histogram.hpp"
#include "telementor/core/thread_priority.hpp"
#include "telementor/hrtc/servo.hpp"

namespace telementor::hrtc {

/// CLOCK_MONOTONIC now (the clock of the servo's and the baseline's deadlines). noexcept.
[[nodiscard]] core::Nanos monotonic_now() noexcept;
/// Sleeps until monotonic time `t` (clock_nanosleep TIMER_ABSTIME, EINTR retried). noexcept.
void sleep_until_monotonic(core::Nanos t) noexcept;

/// True when `t` lies in an "on" window: window <= 0 means always on; else the windows
/// alternate on/off from `epoch` (on first); before `epoch` is off. noexcept.
[[nodiscard]] bool baseline_window_on(core::Nanos t, core::Nanos epoch, core::Nanos window) noexcept;

struct HostBaselineConfig {
  core::Nanos period = std::chrono::milliseconds(1);  ///< the servo period
  bool realtime = true;  ///< ask for SCHED_FIFO at `priority` (as the servo)
  int priority = 80;     ///< SCHED_FIFO 1..99
  int cpu = -1;          ///< the servo's CPU (-1: no affinity)
  core::Nanos window{0};  ///< 0: always on; else alternate on/off windows of this length
};

/// The bare 1 kHz thread. Not copyable; start() once, stop() (idempotent) before reading.
class HostBaseline {
 public:
  /// Throws InvalidArgument on a period <= 0, a window < 0 or a priority outside 1..99.
  explicit HostBaseline(HostBaselineConfig config);
  ~HostBaseline();
  HostBaseline(const HostBaseline&) = delete;
  HostBaseline& operator=(const HostBaseline&) = delete;

  /// Starts the thread with the servo's real-time settings (best effort: a refusal is in
  /// realtime_result()); its windows count from `epoch` (monotonic_now() time).
  void start(core::Nanos epoch);
  /// Stops and joins (within one period, or 20 ms in an off window). Idempotent.
  void stop() noexcept;

  /// The baseline's wake-ups (period, lateness); read after stop().
  [[nodiscard]] const ServoTiming& timing() const noexcept { return *timing_; }
  [[nodiscard]] const core::RealtimeResult& realtime_result() const noexcept { return rt_; }
  [[nodiscard]] const HostBaselineConfig& config() const noexcept { return config_; }
  [[nodiscard]] core::Nanos epoch() const noexcept { return epoch_; }

 private:
  void run() noexcept;

  HostBaselineConfig config_;
  std::unique_ptr<ServoTiming> timing_;
  core::Nanos epoch_{0};
  std::atomic<bool> stop_{false};
  std::atomic<bool> go_{false};
  core::RealtimeResult rt_{};
  std::thread thread_;
};

/// Counters of the host that explain a stall, read from /proc and the cgroup. Each figure
/// is cumulative since boot (or since the cgroup was made); compare two readings.
struct HostCounters {
  bool have_steal = false;
  double steal_s = 0.0;  ///< /proc/stat "cpu" steal: time a hypervisor ran something else
  bool have_throttle = false;
  std::uint64_t throttled_periods = 0;  ///< cgroup cpu.stat nr_throttled (CPU quota hit)
  double throttled_s = 0.0;             ///< cgroup cpu.stat throttled_usec / throttled_time
  bool hypervisor = false;              ///< /proc/cpuinfo flags has "hypervisor"
  double load_1min = -1.0;              ///< /proc/loadavg (-1: unknown)
};

/// Reads the counters of this host (best effort: a file that cannot be read leaves its fields unset).
[[nodiscard]] HostCounters read_host_counters();
/// Steal seconds from /proc/stat's text (its "cpu " line, the 8th value, USER_HZ ticks); false if absent.
[[nodiscard]] bool parse_proc_stat_steal(std::string_view text, double ticks_per_s, double& steal_s);
/// nr_throttled and the throttled time from a cgroup cpu.stat's text (v2 throttled_usec or
/// v1 throttled_time in ns); false if absent.
[[nodiscard]] bool parse_cgroup_throttling(std::string_view text, std::uint64_t& periods, double& seconds);

/// What judge_host() found.
struct HostVerdict {
  bool holds = false;                ///< p99.9 of the period < 1.5 periods, and measured
  std::vector<std::string> reasons;  ///< why not (empty when it holds or none was found)
  std::string line;                  ///< one line for a person, e.g. "host holds 1000 Hz: ..."
};

/// The verdict on a baseline's period over one run of `run_s` seconds: holds when its
/// p99.9 is under 1.5 periods (at least 100 periods measured). Reasons when not: no
/// SCHED_FIFO (the OS's error), hypervisor steal time during the run, cgroup CPU throttling
/// during the run, a hypervisor with stalls beyond 2 periods but no steal accounting, else
/// other load on the machine (the load average).
[[nodiscard]] HostVerdict judge_host(const core::DurationSummary& period, core::Nanos nominal,
                                     const core::RealtimeResult& realtime, const HostCounters& before,
                                     const HostCounters& after, double run_s);

}  // namespace telementor::hrtc
