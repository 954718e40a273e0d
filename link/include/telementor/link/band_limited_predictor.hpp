#pragma once
// Band-limited delay compensation. The receive-side predictors extrapolate over the whole
// playout delay T_d^max (tens of ms) with a Taylor series in p, v, a, j, whose gain grows
// like (ωτ)³ with frequency: a few millimetres of 8 Hz hand-arm vibration at the other site
// come out as centimetres, and in the bilateral telementoring loop (each site's guiding
// force moves the other's stylus) that gain closes the loop above one — the forces
// saturate. Human intended motion lives below a few hertz (minimum-jerk strokes), so only
// that part is worth predicting: this decorator passes the prediction's increment over the
// newest received state through a critically damped second-order low-pass at
// `bandwidth_hz`, so low frequencies get the full compensation and high frequencies see the
// plain delayed state (the `none` predictor's behaviour, which the loop tolerates).
//
// Times in seconds on the sender's clock (the StatePredictor seam); predict() is called once
// per playout slot in increasing time and carries the filter state (mutable).
// Real-time safety: noexcept, allocation-free.

#include "telementor/link/state_predictor.hpp"

namespace telementor::link {

class BandLimitedPredictor final : public StatePredictor {
 public:
  /// Longest horizon compensated, s: beyond it the state is predicted this far only.
  static constexpr double kMaxHorizonS = 0.25;
  /// `inner` outlives this. bandwidth_hz <= 0 passes `inner` through unchanged.
  /// max_cycles > 0 also lowers the cutoff on long horizons to max_cycles / horizon: the
  /// compensation's loop gain grows with f·τ, so the band that is safe to predict over 100 ms
  /// is not over 250 ms (0 = bandwidth_hz at every horizon).
  BandLimitedPredictor(StatePredictor& inner, double bandwidth_hz, double max_cycles = 0.0) noexcept
      : inner_(inner), bandwidth_hz_(bandwidth_hz), max_cycles_(max_cycles) {}
  void reset() noexcept override;
  void observe(double t_s, const predictor::MotionState& state) noexcept override;
  [[nodiscard]] predictor::MotionState predict(double t_s) const noexcept override;
  void set_bandwidth_hz(double hz) noexcept { bandwidth_hz_ = hz; }
  [[nodiscard]] double bandwidth_hz() const noexcept { return bandwidth_hz_; }
  /// The cutoff used for a prediction `horizon_s` past the newest state, Hz.
  [[nodiscard]] double cutoff_hz(double horizon_s) const noexcept;

 private:
  StatePredictor& inner_;
  double bandwidth_hz_;
  double max_cycles_;
  predictor::MotionState last_{};
  double last_t_s_ = 0.0;
  bool have_last_ = false;
  // Two cascaded first-order stages per component (critically damped), on the increment.
  mutable predictor::MotionState stage1_{}, stage2_{};
  mutable double last_predict_t_s_ = 0.0;
  mutable bool have_filter_ = false;
};

/// `config` with auto told the band limit its predictions pass through
/// (AutoSelectConfig::scored_band_hz / _cycles), so it scores what the loop renders. Every
/// link that puts a BandLimitedPredictor over a RemotePredictor builds its config with this.
[[nodiscard]] inline predictor::RemotePredictorConfig scored_through_band(predictor::RemotePredictorConfig config,
                                                                          double bandwidth_hz, double max_cycles) {
  config.auto_select.scored_band_hz = bandwidth_hz > 0.0 ? bandwidth_hz : 0.0;
  config.auto_select.scored_band_cycles = bandwidth_hz > 0.0 && max_cycles > 0.0 ? max_cycles : 0.0;
  return config;
}

}  // namespace telementor::link
