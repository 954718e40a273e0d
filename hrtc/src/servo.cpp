#include "telementor/error.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/hrtc/host_baseline.hpp"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <stdexcept>

namespace telementor::hrtc {

namespace {

bool all_finite(const MotionState& s) noexcept {
  return s.position_mm.allFinite() && s.velocity_mm_s.allFinite() && s.acceleration_mm_s2.allFinite() &&
         s.jerk_mm_s3.allFinite();
}

}  // namespace

core::Nanos monotonic_now() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return core::Nanos{static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec};
}

void sleep_until_monotonic(core::Nanos t) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t.count() / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t.count() % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

bool baseline_window_on(core::Nanos t, core::Nanos epoch, core::Nanos window) noexcept {
  if (window <= core::Nanos{0}) return true;
  if (t < epoch) return false;
  return ((t - epoch) / window) % 2 == 0;
}

ServoLoop::ServoLoop(HapticDevice& device, MotionEstimator& estimator, link::RemoteLink& link, Controller& controller,
                     TickObserver* observer, PassivityController* passivity, OscillationDetector* oscillation) noexcept
    : device_(device),
      estimator_(estimator),
      link_(link),
      controller_(controller),
      observer_(observer),
      passivity_(passivity),
      oscillation_(oscillation) {}

void ServoLoop::tick(core::Nanos now) noexcept {
  TickState s;
  s.now = now;
  s.dt_s = have_last_ ? std::max(0.0, core::to_seconds(now - last_.now)) : 0.0;
  s.index = ticks_.load(std::memory_order_relaxed);

  device_.begin_frame(now);
  s.measured_mm = device_.read_position();
  bool ok = true;
  if (!s.measured_mm.allFinite()) {
    // A broken reading must neither reach the peer nor poison the filter.
    ++faults_.bad_position;
    estimator_.reset();
    s.local = last_.local;
    ok = false;
  } else {
    s.local = estimator_.update(s.measured_mm, s.dt_s);
    if (!all_finite(s.local)) {
      ++faults_.bad_estimate;
      estimator_.reset();
      s.local = MotionState{};
      s.local.position_mm = s.measured_mm;
      ok = false;
    }
  }
  if (ok) {
    // The books as of the last tick travel with this sample (the peer's observer needs them).
    if (passivity_ != nullptr) link_.set_local_energy(passivity_->local_energy());
    link_.push_local(now, s.local);
  }
  s.remote = link_.remote(now);
  // The controller runs every tick so its ramps and delay filter keep time.
  s.commanded_n = controller_.compute(now, s.local, s.remote);
  if (!ok) s.commanded_n.setZero();
  if (passivity_ != nullptr) {
    s.commanded_n = passivity_->apply(s.dt_s, s.local.velocity_mm_s, s.commanded_n, s.remote);
    s.damping_n = passivity_->damping_n();
  }
  s.sent_n = device_.write_force(s.commanded_n);
  if (passivity_ != nullptr) passivity_->book(s.dt_s, s.local.velocity_mm_s, s.sent_n);
  if (oscillation_ != nullptr) oscillation_->add(s.dt_s, s.sent_n);
  device_.end_frame();
  s.envelope = controller_.envelope();

  last_ = s;
  have_last_ = true;
  ticks_.store(s.index + 1, std::memory_order_relaxed);
  if (observer_ != nullptr) observer_->on_tick(last_);
}

void ServoTiming::record(core::Nanos deadline, core::Nanos wake, core::Nanos done, core::Nanos period) noexcept {
  if (have_wake_) {
    period_.add(wake - last_wake_);
    if (split_window_ > core::Nanos{0})
      (baseline_window_on(wake, split_epoch_, split_window_) ? period_on_ : period_off_).add(wake - last_wake_);
  }
  last_wake_ = wake;
  have_wake_ = true;
  compute_.add(done - wake);
  lateness_.add(wake - deadline);
  ++ticks_;
  if (done > deadline + period) ++overruns_;
}

core::Nanos next_deadline(core::Nanos deadline, core::Nanos done, core::Nanos period, std::uint64_t& missed) noexcept {
  missed = 0;
  core::Nanos next = deadline + period;
  if (period > core::Nanos{0} && done >= next) {
    missed = static_cast<std::uint64_t>((done - next) / period) + 1;
    next += period * static_cast<std::int64_t>(missed);
  }
  return next;
}

void run_simulated(ServoLoop& loop, core::SimulatedClock& clock, core::Nanos period, std::uint64_t ticks, ServoTiming* timing,
                   const std::function<void(core::Nanos)>& after) {
  if (period <= core::Nanos{0}) throw InvalidArgument("run_simulated: period must be > 0");
  core::Nanos deadline = clock.now();
  for (std::uint64_t i = 0; i < ticks; ++i) {
    if (clock.now() < deadline) clock.set(deadline);
    const core::Nanos wake = clock.now();
    loop.tick(wake);
    loop.after_tick();
    if (after) after(wake);
    const core::Nanos done = clock.now();
    std::uint64_t missed = 0;
    const core::Nanos next = next_deadline(deadline, done, period, missed);
    if (timing != nullptr) {
      timing->record(deadline, wake, done, period);
      timing->add_missed(missed);
    }
    deadline = next;
  }
}

ServoThread::ServoThread(ServoThreadConfig config) : config_(config), timing_(std::make_unique<ServoTiming>()) {
  if (config_.period <= core::Nanos{0}) throw InvalidArgument("servo thread: period must be > 0");
  if (config_.priority < 1 || config_.priority > 99)
    throw InvalidArgument("servo thread: SCHED_FIFO priority must be 1..99");
}

ServoThread::~ServoThread() { stop(); }

void ServoThread::start(ServoLoop& loop, const core::Clock& servo_clock) {
  if (thread_.joinable()) throw StateError("servo thread: already started");
  go_.store(false);
  stop_.store(false);
  thread_ = std::thread([this, &loop, &servo_clock] {
    while (!go_.load(std::memory_order_acquire)) std::this_thread::yield();
    run(loop, servo_clock);
  });
  // Real-time settings are applied here (setup), each refusal reported. Under best_effort
  // none is fatal: a shared CI box or a container without CAP_SYS_NICE still runs the servo.
  const core::RealtimeRequest request{
      .priority = config_.realtime ? config_.priority : 0, .cpu = config_.cpu, .lock_memory = config_.lock_memory};
  rt_result_ = core::apply_realtime(thread_, request);
  const std::string granted = rt_result_.granted_text(), refused = rt_result_.refused_text();
  rt_report_ = "servo " + std::to_string(1e9 / static_cast<double>(config_.period.count())).substr(0, 6) +
               " Hz: " + (granted.empty() ? std::string("no real-time settings") : granted) +
               (refused.empty() ? std::string() : "; refused: " + refused);
  try {
    core::enforce_policy(rt_result_, config_.realtime_policy, "servo thread");
  } catch (...) {
    stop();  // releases the waiting thread before its first tick and joins it
    throw;
  }
  running_.store(true, std::memory_order_release);
  go_.store(true, std::memory_order_release);
}

void ServoThread::stop() noexcept {
  stop_.store(true, std::memory_order_release);
  go_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
  running_.store(false, std::memory_order_release);
}

void ServoThread::run(ServoLoop& loop, const core::Clock& servo_clock) noexcept {
  const core::Nanos period = config_.period;
  core::Nanos deadline = monotonic_now() + period;
  while (!stop_.load(std::memory_order_acquire)) {
    sleep_until_monotonic(deadline);
    const core::Nanos wake = monotonic_now();
    loop.tick(servo_clock.now());
    loop.after_tick();  // the link's own send, if it sends from here: servo-thread time, so in `done`
    const core::Nanos done = monotonic_now();
    timing_->record(deadline, wake, done, period);
    std::uint64_t missed = 0;
    deadline = next_deadline(deadline, done, period, missed);
    timing_->add_missed(missed);
  }
}

}  // namespace telementor::hrtc
