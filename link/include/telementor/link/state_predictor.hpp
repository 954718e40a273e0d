#pragma once
// The seam between the jitter buffer and the receive-side predictor, so the buffer's
// timing logic is tested on its own and the predictor (predictor::RemotePredictor: none,
// first-order, the 4-state KF, the adaptive switch, or auto, which scores them all against the
// played samples over the horizon the buffer asks for, T_d^max) is plugged in by the channel.
//
// Times are seconds on the sender's clock, relative to a session epoch the caller picks.
// Real-time safety: every member is noexcept and allocation-free.

#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::link {

class StatePredictor {
 public:
  virtual ~StatePredictor() = default;
  /// Forgets history (link down, new session).
  virtual void reset() noexcept = 0;
  /// Feeds one sample; t_s increases from call to call.
  virtual void observe(double t_s, const predictor::MotionState& state) noexcept = 0;
  /// The state at t_s ≥ the last observed time.
  [[nodiscard]] virtual predictor::MotionState predict(double t_s) const noexcept = 0;
};

/// The production predictor: telementor::predictor::RemotePredictor behind the seam.
class RemoteStatePredictor final : public StatePredictor {
 public:
  explicit RemoteStatePredictor(const predictor::RemotePredictorConfig& config = {});
  void reset() noexcept override;
  void observe(double t_s, const predictor::MotionState& state) noexcept override;
  [[nodiscard]] predictor::MotionState predict(double t_s) const noexcept override;
  /// The wrapped predictor (method switching incl. auto, adaptive-state flag, auto's choice).
  [[nodiscard]] predictor::RemotePredictor& inner() noexcept { return predictor_; }

 private:
  predictor::RemotePredictor predictor_;
};

}  // namespace telementor::link
