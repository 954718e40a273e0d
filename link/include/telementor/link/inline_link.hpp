#pragma once
// A haptic link without threads: the HapticChannel runs on the caller's thread, polled from
// remote(). For experiments and tests that run two sites in one process in simulated time
// (MemoryTransport + the emulator + SimulatedClock), so a whole telementoring session is
// deterministic and runs faster than real time. The real-time twin is HapticLink; both
// turn playout frames into a RemoteView the same way (view_of()).
//
// Real-time safety: push_local() and remote() are noexcept and allocation-free, but they do
// the channel's transport I/O inline, so use this only with in-memory transports.

#include "telementor/link/haptic_channel.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/remote_link.hpp"
#include "telementor/link/band_limited_predictor.hpp"
#include "telementor/link/state_predictor.hpp"

namespace telementor::link {

class InlineLink final : public RemoteLink, private PlayoutSink {
 public:
  /// `transport` outlives the link. Throws std::invalid_argument on a bad config.
  InlineLink(core::DatagramTransport& transport, const HapticLinkConfig& config);
  InlineLink(const InlineLink&) = delete;
  InlineLink& operator=(const InlineLink&) = delete;

  /// Sends this tick's local state at once.
  void push_local(core::Nanos now, const MotionState& local) noexcept override;
  void set_local_energy(const PortEnergy& energy) noexcept override { local_energy_ = energy; }
  /// Polls the channel at `now`, then returns the newest playout frame's view.
  [[nodiscard]] RemoteView remote(core::Nanos now) noexcept override;
  void set_method(predictor::Method method) noexcept override { predictor_.inner().set_method(method); }
  [[nodiscard]] predictor::Method method() const noexcept override { return predictor_.inner().method(); }

  [[nodiscard]] HapticChannel& channel() noexcept { return channel_; }
  /// T_d^max now (the constant playout delay the remote state carries before prediction).
  [[nodiscard]] core::Nanos max_delay() const noexcept { return channel_.jitter_buffer().max_delay(); }

 private:
  void on_frame(const PlayoutFrame& f) noexcept override {
    frame_ = f;
    have_frame_ = true;
  }
  void on_link_down(core::Nanos) noexcept override { have_frame_ = false; }

  HapticLinkConfig config_;
  mutable RemoteStatePredictor predictor_;
  BandLimitedPredictor band_;
  HapticChannel channel_;
  PlayoutFrame frame_;
  bool have_frame_ = false;
  PortEnergy local_energy_{};
};

}  // namespace telementor::link
