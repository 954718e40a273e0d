#include "site_link.hpp"

#include <sstream>
#include <stdexcept>

#if __has_include("telementor/hrtc/haptic_link.hpp")
#include "telementor/hrtc/asio_udp_transport.hpp"
#include "telementor/hrtc/haptic_link.hpp"
#include "telementor/netem/config.hpp"
#include "telementor/netem/netem.hpp"
#define TELEMENTOR_HAVE_HAPTIC_LINK 1
#endif

namespace telementor::hrtc {

namespace {

class SoloLink final : public SiteLink {
 public:
  RemoteLink& remote_link() noexcept override { return link_; }
  void start() override {}
  void stop() noexcept override {}
  [[nodiscard]] LinkStatus status() noexcept override { return LinkStatus::down; }

 private:
  NullLink link_;
};

#ifdef TELEMENTOR_HAVE_HAPTIC_LINK
Nanos ms(double v) { return from_seconds(v * 1e-3); }

// UDP socket → (optional) egress emulator → haptic channel on its own thread.
class UdpSiteLink final : public SiteLink {
 public:
  UdpSiteLink(const HrtcConfig& c, const Clock& clock) {
    link::AsioUdpConfig u;
    u.local = Endpoint::parse(c.network.local);
    u.peer = Endpoint::parse(c.network.peer);
    // Received samples are stamped on this thread: starved, it stamps them late, the
    // measured delay (and T_d^max with it) balloons and the playout stalls. Real-time, just
    // below the servo, when the servo is.
    u.realtime_priority = c.servo.thread.realtime ? std::max(1, c.servo.thread.priority - 10) : 0;
    // The channel thread reads the socket itself: one hand-off (and one thread to starve)
    // less between a datagram and its playout slot (tools/bench/link_bench).
    u.receive = link::AsioUdpConfig::Receive::caller;
    udp_ = std::make_unique<link::AsioUdpTransport>(u, clock);
    DatagramTransport* transport = udp_.get();
    if (!c.emulator.resolved.empty()) {
      const std::filesystem::path base = c.source.empty() ? std::filesystem::path{} : std::filesystem::path(c.source).parent_path();
      netem_ = std::make_unique<netem::NetemTransport>(*udp_, netem::NetemConfig::parse(c.emulator.resolved, base),
                                                       c.emulator.seed, clock);
      transport = netem_.get();
    }
    link::HapticLinkConfig lc;
    lc.channel.role = c.role == Role::mentor ? link::Role::mentor : link::Role::trainee;
    lc.channel.sample_period = c.servo.thread.period;
    lc.channel.hello_interval = from_seconds(std::min(c.network.handshake_timeout_s, 0.2));
    const JitterBufferSection& j = c.jitter_buffer;
    link::JitterBufferConfig& jb = lc.channel.jitter;
    jb.mode = j.measured ? link::DelayBudgetMode::measured : link::DelayBudgetMode::preset;
    jb.preset_max_delay = ms(j.preset_max_delay_ms);
    jb.percentile = j.percentile;
    jb.margin = ms(j.margin_ms);
    jb.hysteresis = ms(j.hysteresis_ms);
    jb.window = static_cast<std::size_t>(j.window);
    jb.min_samples = static_cast<std::size_t>(j.min_samples);
    jb.update_interval = ms(j.update_interval_ms);
    jb.min_max_delay = ms(j.min_max_delay_ms);
    jb.max_max_delay = ms(j.max_max_delay_ms);
    jb.max_missing_steps = j.max_missing_steps;
    jb.capacity = static_cast<std::size_t>(j.capacity);
    lc.predictor = c.predictor.config;
    lc.prediction_bandwidth_hz = c.predictor.bandwidth_hz;
    // The channel thread feeds the servo its playout frames every T_s: starved by other
    // work it hands over stale, jerky states, so it runs real-time just below the servo.
    lc.realtime_priority = c.servo.thread.realtime ? std::max(1, c.servo.thread.priority - 10) : 0;
    link_ = std::make_unique<link::HapticLink>(*transport, clock, lc, &udp_->doorbell());
  }
  ~UdpSiteLink() override { stop(); }

  RemoteLink& remote_link() noexcept override { return *link_; }
  void start() override { link_->start(); }
  void stop() noexcept override { link_->stop(); }
  // Called from the main thread only: HapticLink::status() serves one monitoring thread.
  [[nodiscard]] LinkStatus status() noexcept override { return link::to_link_status(link_->status().state); }
  [[nodiscard]] LinkHealth health() noexcept override {
    const link::ChannelStatus s = link_->status();
    return {link::to_link_status(s.state), to_seconds(s.max_delay) * 1e3, to_seconds(s.jitter) * 1e3};
  }
  [[nodiscard]] std::string stats_json() override {
    const link::ChannelStatus s = link_->status();
    const link::ChannelCounters& k = s.counters;
    std::ostringstream o;
    o << "{\"state\":\"" << link::to_string(s.state) << "\",\"max_delay_ms\":" << to_seconds(s.max_delay) * 1e3
      << ",\"rtt_ms\":" << to_seconds(s.rtt) * 1e3 << ",\"jitter_ms\":" << to_seconds(s.jitter) * 1e3
      << ",\"samples_sent\":" << k.samples_sent << ",\"datagrams_sent\":" << k.datagrams_sent
      << ",\"send_failures\":" << k.send_failures << ",\"datagrams_received\":" << k.datagrams_received
      << ",\"malformed\":" << k.malformed << ",\"rejected\":" << k.rejected
      << ",\"hellos_received\":" << k.hellos_received << ",\"byes_received\":" << k.byes_received
      << ",\"state_changes\":" << k.state_changes << ",\"time_down_s\":" << to_seconds(k.time_down)
      << ",\"dropped_pushes\":" << link_->dropped_pushes();
    if (netem_) {
      const netem::Tally& t = netem_->tally();
      o << ",\"netem\":{\"submitted\":" << t.submitted << ",\"dropped\":" << t.dropped
        << ",\"delivered\":" << t.delivered << ",\"duplicated\":" << t.duplicated << ",\"reordered\":" << t.reordered
        << "}";
    }
    o << "}";
    return o.str();
  }

 private:
  std::unique_ptr<link::AsioUdpTransport> udp_;
  std::unique_ptr<netem::NetemTransport> netem_;
  std::unique_ptr<link::HapticLink> link_;
};
#endif

}  // namespace

std::unique_ptr<SiteLink> make_site_link(const HrtcConfig& config, const Clock& clock, bool solo) {
  if (solo) {
    auto link = std::make_unique<SoloLink>();
    link->remote_link().set_method(config.predictor.config.method);
    return link;
  }
#ifdef TELEMENTOR_HAVE_HAPTIC_LINK
  return std::make_unique<UdpSiteLink>(config, clock);
#else
  (void)clock;
  throw std::runtime_error("this build has no haptic channel (telementor::link); run with --solo");
#endif
}

}  // namespace telementor::hrtc
