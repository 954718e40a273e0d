#pragma once
// The haptic servo loop: one tick per servo period,
//   read device → estimate p/v/a/j → push to the link → take the remote state →
//   guiding force → clamp (in HapticDevice::write_force) → write,
// plus the thread that runs it on absolute deadlines and measures itself, and a
// simulated-time driver so tests run the very same tick deterministically.
//
// Real-time safety: ServoLoop::tick and ServoTiming::record are noexcept and do no heap
// allocation, take no locks and do no I/O (tests/hrtc/servo_alloc_test.cpp counts
// allocations over 10^4 ticks). Everything else here is setup or reporting.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "telementor/core/histogram.hpp"
#include "telementor/core/thread_priority.hpp"
#include "telementor/hrtc/controller.hpp"
#include "telementor/hrtc/device.hpp"
#include "telementor/hrtc/estimator.hpp"
#include "telementor/hrtc/passivity.hpp"
#include "telementor/link/remote_link.hpp"

namespace telementor::hrtc {

/// Everything one tick saw and did (for observers and tests).
struct TickState {
  core::Nanos now{0};                ///< servo clock at the start of the tick
  double dt_s = 0.0;           ///< since the previous tick (0 on the first)
  Vec3 measured_mm = Vec3::Zero();  ///< device reading, device frame
  MotionState local{};         ///< sender-side estimate that went to the link
  link::RemoteView remote{};         ///< what the link returned
  Vec3 commanded_n = Vec3::Zero();  ///< controller output before the clamp (passivity damping included)
  Vec3 damping_n = Vec3::Zero();    ///< of which the passivity controller's damping
  Vec3 sent_n = Vec3::Zero();       ///< what the device actually got
  double envelope = 0.0;       ///< controller envelope 0…1
  std::uint64_t index = 0;     ///< tick number since start
};

/// Called at the end of every tick, on the servo thread. Implementations must be
/// real-time safe (e.g. push into a boost::lockfree::spsc_queue and return).
class TickObserver {
 public:
  virtual ~TickObserver() = default;
  virtual void on_tick(const TickState& tick) noexcept = 0;
};

/// Counters of faults the loop contained instead of passing on.
struct ServoFaults {
  std::uint64_t bad_position = 0;  ///< non-finite device reading: estimator reset, force zero
  std::uint64_t bad_estimate = 0;  ///< non-finite estimate: estimator reset, force zero
};

/// One site's servo loop. Not thread-safe: one thread ticks it (the servo thread or a
/// simulated driver); other threads read only atomics (ticks()).
class ServoLoop {
 public:
  /// `passivity` (optional) books the port energy, sends it with the samples and damps what
  /// the channel would create; `oscillation` (optional) watches the force sent. Both outlive
  /// the loop.
  ServoLoop(HapticDevice& device, MotionEstimator& estimator, link::RemoteLink& link, Controller& controller,
            TickObserver* observer = nullptr, PassivityController* passivity = nullptr,
            OscillationDetector* oscillation = nullptr) noexcept;

  /// One servo tick at servo-clock time `now` (monotone). noexcept, allocation-, lock-
  /// and I/O-free.
  void tick(core::Nanos now) noexcept;
  /// After the tick, on the same thread: the link's after_tick() (its non-blocking send, when
  /// it sends from the servo thread). noexcept, allocation- and lock-free, never blocks.
  void after_tick() noexcept { link_.after_tick(); }

  [[nodiscard]] const TickState& last() const noexcept { return last_; }
  [[nodiscard]] std::uint64_t ticks() const noexcept { return ticks_.load(std::memory_order_relaxed); }
  [[nodiscard]] const ServoFaults& faults() const noexcept { return faults_; }
  [[nodiscard]] HapticDevice& device() noexcept { return device_; }
  [[nodiscard]] Controller& controller() noexcept { return controller_; }
  [[nodiscard]] link::RemoteLink& link() noexcept { return link_; }
  [[nodiscard]] PassivityController* passivity() noexcept { return passivity_; }
  [[nodiscard]] OscillationDetector* oscillation() noexcept { return oscillation_; }

 private:
  HapticDevice& device_;
  MotionEstimator& estimator_;
  link::RemoteLink& link_;
  Controller& controller_;
  TickObserver* observer_;
  PassivityController* passivity_;
  OscillationDetector* oscillation_;
  TickState last_{};
  bool have_last_ = false;
  ServoFaults faults_{};
  std::atomic<std::uint64_t> ticks_{0};
};

/// A servo thread's own timing: period between wake-ups, compute time of the tick,
/// lateness of the wake-up, and overruns (a tick that ended after the next deadline).
/// The histograms are allocated by the constructor (setup time); record() is real-time safe.
class ServoTiming {
 public:
  /// One tick that was due at `deadline`, woke at `wake` and finished at `done`.
  void record(core::Nanos deadline, core::Nanos wake, core::Nanos done, core::Nanos period) noexcept;
  /// Counts deadlines skipped to catch up after an overrun.
  void add_missed(std::uint64_t n) noexcept { missed_ += n; }
  /// Forgets the last wake-up: the next record() adds no period (a loop that paused on purpose).
  void restart() noexcept { have_wake_ = false; }
  /// Also sorts every period by the host baseline's windows (baseline_window_on(wake, epoch,
  /// window) in host_baseline.hpp) into period_baseline_on()/off(); window 0 = no split. Setup.
  void split_by_baseline(core::Nanos epoch, core::Nanos window) noexcept {
    split_epoch_ = epoch;
    split_window_ = window;
  }

  [[nodiscard]] const core::DurationHistogram& period() const noexcept { return period_; }
  [[nodiscard]] const core::DurationHistogram& compute() const noexcept { return compute_; }
  [[nodiscard]] const core::DurationHistogram& lateness() const noexcept { return lateness_; }
  /// Periods that ended while the host baseline ran / was paused (empty without a split).
  [[nodiscard]] const core::DurationHistogram& period_baseline_on() const noexcept { return period_on_; }
  [[nodiscard]] const core::DurationHistogram& period_baseline_off() const noexcept { return period_off_; }
  [[nodiscard]] core::Nanos split_window() const noexcept { return split_window_; }
  [[nodiscard]] std::uint64_t ticks() const noexcept { return ticks_; }
  [[nodiscard]] std::uint64_t overruns() const noexcept { return overruns_; }
  [[nodiscard]] std::uint64_t missed() const noexcept { return missed_; }

 private:
  core::DurationHistogram period_;
  core::DurationHistogram compute_;
  core::DurationHistogram lateness_;
  core::DurationHistogram period_on_;
  core::DurationHistogram period_off_;
  core::Nanos split_epoch_{0};
  core::Nanos split_window_{0};
  core::Nanos last_wake_{0};
  bool have_wake_ = false;
  std::uint64_t ticks_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t missed_ = 0;
};

/// The deadline after `deadline` given that the tick finished at `done`: deadline +
/// period, or, after an overrun, the first deadline on the same grid still in the future
/// (the skipped ones are returned in `missed`). Shared by the real and simulated drivers.
[[nodiscard]] core::Nanos next_deadline(core::Nanos deadline, core::Nanos done, core::Nanos period, std::uint64_t& missed) noexcept;

/// Runs `ticks` servo ticks in simulated time: for each, sets the clock to the deadline,
/// ticks, then calls `after(now)` (tests step fakes there; it may advance the clock to
/// emulate compute time). Deadlines, overruns and timing as the real thread.
void run_simulated(ServoLoop& loop, core::SimulatedClock& clock, core::Nanos period, std::uint64_t ticks,
                   ServoTiming* timing = nullptr, const std::function<void(core::Nanos)>& after = {});

struct ServoThreadConfig {
  core::Nanos period = std::chrono::milliseconds(1);  ///< 1 kHz
  bool realtime = true;     ///< try SCHED_FIFO at `priority`
  int priority = 80;        ///< SCHED_FIFO priority 1…99
  int cpu = -1;             ///< pin to this CPU (−1: no affinity)
  bool lock_memory = true;  ///< try mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)
  /// What a refused setting means: best_effort runs on and reports it, enforce makes start()
  /// throw telementor::RealtimeError.
  core::RealtimePolicy realtime_policy = core::RealtimePolicy::best_effort;
};

/// Runs a ServoLoop on its own thread at absolute deadlines (clock_nanosleep on
/// CLOCK_MONOTONIC, TIMER_ABSTIME), with SCHED_FIFO, affinity and mlockall as
/// core::apply_realtime() grants them. The loop is ticked with `servo_clock.now()`.
class ServoThread {
 public:
  explicit ServoThread(ServoThreadConfig config = {});
  ~ServoThread();
  ServoThread(const ServoThread&) = delete;
  ServoThread& operator=(const ServoThread&) = delete;

  /// Starts ticking; returns once the thread has applied its real-time settings. Under
  /// realtime_policy enforce a refused setting stops the thread again and throws
  /// telementor::RealtimeError naming it (before the first tick).
  void start(ServoLoop& loop, const core::Clock& servo_clock);
  /// Stops after the current tick and joins. Idempotent.
  void stop() noexcept;
  [[nodiscard]] bool running() const noexcept { return running_.load(std::memory_order_acquire); }

  /// One line on what real-time settings were applied and which were refused, e.g.
  /// "servo 1000 Hz: cpu 1; refused: SCHED_FIFO 80: Operation not permitted".
  [[nodiscard]] const std::string& realtime_report() const noexcept { return rt_report_; }
  /// The same, structured: asked for, granted, and the OS's errors (after start()).
  [[nodiscard]] const core::RealtimeResult& realtime_result() const noexcept { return rt_result_; }
  /// Timing; read it after stop() (the servo thread writes it while running).
  [[nodiscard]] const ServoTiming& timing() const noexcept { return *timing_; }
  [[nodiscard]] const ServoThreadConfig& config() const noexcept { return config_; }
  /// ServoTiming::split_by_baseline on this thread's timing; call before start().
  void split_timing_by(core::Nanos epoch, core::Nanos window) noexcept { timing_->split_by_baseline(epoch, window); }

 private:
  void run(ServoLoop& loop, const core::Clock& servo_clock) noexcept;

  ServoThreadConfig config_;
  std::unique_ptr<ServoTiming> timing_;  // allocated at setup
  std::atomic<bool> stop_{false};
  std::atomic<bool> go_{false};  // released once the real-time settings are applied
  std::atomic<bool> running_{false};
  std::string rt_report_;
  core::RealtimeResult rt_result_{};
  std::thread thread_;
};

}  // namespace telementor::hrtc
