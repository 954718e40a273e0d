#pragma once
// Fault injection: a clock that jumps once. hrtc --clock-step-at 3s --clock-step 1s gives the
// servo, the haptic link and the VE channel a clock that runs with its base until 3 s after
// start and then reads 1 s ahead: "the peer's clock stepped by 1 s", as an NTP step on a
// site whose time line is not monotonic would look to the other site. The position log
// keeps the host's unstepped monotonic clock, so logs of both sites stay comparable.

#include "telementor/core/clock.hpp"

namespace telementor::hrtc {

/// base.now(), plus `step` once `at` has passed since construction. A negative step makes
/// the clock go backwards once, which breaks the Clock contract on purpose (it is the fault).
/// Real-time safe: one base read, a compare and an add.
class SteppedClock final : public core::Clock {
 public:
  SteppedClock(const core::Clock& base, core::Nanos at, core::Nanos step) noexcept
      : base_(base), step_at_(base.now() + at), step_(step) {}
  [[nodiscard]] core::Nanos now() const noexcept override {
    const core::Nanos t = base_.now();
    return t < step_at_ ? t : t + step_;
  }
  /// The base clock's time at which the step happens.
  [[nodiscard]] core::Nanos step_time() const noexcept { return step_at_; }

 private:
  const core::Clock& base_;
  core::Nanos step_at_;
  core::Nanos step_;
};

}  // namespace telementor::hrtc
