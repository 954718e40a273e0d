#include "telementor/hrtc/inline_link.hpp"

#include <algorithm>

namespace telementor::link {

hrtc::RemoteView view_of(Nanos now, LinkState state, bool have_frame, const PlayoutFrame& frame, Nanos mean_delay,
                         const ChannelCounters& c, Nanos bridge_limit) noexcept {
  hrtc::RemoteView v;
  v.status = to_link_status(state);
  v.counters.sent = c.samples_sent;
  v.counters.received = c.samples.played;
  v.counters.lost = c.samples.lost();
  v.counters.late = c.samples.late;
  v.counters.duplicates = c.samples.duplicate;
  v.counters.held = c.samples.concealed;
  if (!have_frame || state != LinkState::up) return v;
  // Bridge the phase between the playout tick and this servo tick.
  const double tau = to_seconds(std::clamp(now - frame.due_time, Nanos{0}, bridge_limit));
  const MotionState& f = frame.state;
  v.state.position_mm = f.position_mm + tau * f.velocity_mm_s + (tau * tau / 2) * f.acceleration_mm_s2 +
                        (tau * tau * tau / 6) * f.jerk_mm_s3;
  v.state.velocity_mm_s = f.velocity_mm_s + tau * f.acceleration_mm_s2 + (tau * tau / 2) * f.jerk_mm_s3;
  v.state.acceleration_mm_s2 = f.acceleration_mm_s2 + tau * f.jerk_mm_s3;
  v.state.jerk_mm_s3 = f.jerk_mm_s3;
  v.fresh = frame.source == PlayoutFrame::Source::received && now - frame.due_time <= bridge_limit * 2;
  v.one_way_delay = frame.one_way_delay > Nanos{0} ? frame.one_way_delay : mean_delay;
  v.playout_delay = frame.max_delay;
  return v;
}

InlineLink::InlineLink(DatagramTransport& transport, const HapticLinkConfig& config)
    : config_(config),
      predictor_(config.predictor),
      band_(predictor_, config.prediction_bandwidth_hz),
      channel_(transport, band_, config.channel, this) {}

void InlineLink::push_local(Nanos now, const hrtc::MotionState& local) noexcept {
  (void)channel_.send_sample(now, local);
}

hrtc::RemoteView InlineLink::remote(Nanos now) noexcept {
  channel_.poll(now);
  return view_of(now, channel_.state(), have_frame_, frame_, channel_.jitter_buffer().delay().mean(),
                 channel_.counters(), config_.channel.sample_period * 2);
}

}  // namespace telementor::link
