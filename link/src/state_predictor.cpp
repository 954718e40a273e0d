#include "telementor/link/state_predictor.hpp"

namespace telementor::link {

RemoteStatePredictor::RemoteStatePredictor(const predictor::RemotePredictorConfig& config) : predictor_(config) {}

void RemoteStatePredictor::reset() noexcept { predictor_.reset(); }

void RemoteStatePredictor::observe(double t_s, const predictor::MotionState& state) noexcept {
  (void)predictor_.observe(t_s, state);
}

predictor::MotionState RemoteStatePredictor::predict(double t_s) const noexcept { return predictor_.predict(t_s); }

}  // namespace telementor::link
