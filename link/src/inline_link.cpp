#include "telementor/link/inline_link.hpp"


namespace telementor::link {

InlineLink::InlineLink(core::DatagramTransport& transport, const HapticLinkConfig& config)
    : config_(config),
      predictor_(config.predictor),
      band_(predictor_, config.prediction_bandwidth_hz),
      channel_(transport, band_, config.channel, this) {}

void InlineLink::push_local(core::Nanos now, const MotionState& local) noexcept {
  (void)channel_.send_sample(now, local);
}

RemoteView InlineLink::remote(core::Nanos now) noexcept {
  channel_.poll(now);
  return view_of(now, channel_.state(), have_frame_, frame_, channel_.jitter_buffer().delay().mean(),
                 channel_.counters(), config_.channel.sample_period * 2);
}

}  // namespace telementor::link
