#include "telementor/link/inline_link.hpp"


namespace telementor::link {

InlineLink::InlineLink(core::DatagramTransport& transport, const HapticLinkConfig& config)
    : config_(config),
      predictor_(scored_through_band(config.predictor, config.prediction_bandwidth_hz, config.prediction_bandwidth_cycles)),
      band_(predictor_, config.prediction_bandwidth_hz, config.prediction_bandwidth_cycles),
      channel_(transport, band_, config.channel, this) {}

void InlineLink::push_local(core::Nanos now, const MotionState& local) noexcept {
  (void)channel_.send_sample(now, local, Vec3::Zero(), 0, local_energy_);
}

RemoteView InlineLink::remote(core::Nanos now) noexcept {
  channel_.poll(now);
  RemoteView v = view_of(now, channel_.state(), have_frame_, frame_, channel_.jitter_buffer().delay().mean(),
                         channel_.counters(), config_.channel.sample_period * 2);
  v.remote_energy_in_mj = channel_.remote_energy().received_mj();
  v.remote_energy_samples = channel_.remote_energy().samples();
  v.peer_starving = channel_.peer_starving();
  v.peer_starved_permille = channel_.peer_starved_permille();
  return v;
}

}  // namespace telementor::link
