#include "site_link.hpp"

#include <sstream>
#include <stdexcept>

#include "telementor/error.hpp"
#include "telementor/hrtc/simulated_pair.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/stack.hpp"
#include "telementor/security/key_file.hpp"

namespace telementor::hrtc {

namespace {

class SoloLink final : public SiteLink {
 public:
  link::RemoteLink& remote_link() noexcept override { return link_; }
  void start() override {}
  void stop() noexcept override {}
  [[nodiscard]] core::LinkState status() noexcept override { return core::LinkState::down; }

 private:
  link::NullLink link_;
};

// The receive-side drop reasons an operator sees, in the order Authenticator::open checks them.
constexpr security::SecurityStatus kDropReasons[] = {
    security::SecurityStatus::unknown_address, security::SecurityStatus::too_short,
    security::SecurityStatus::bad_header,      security::SecurityStatus::wrong_sender,
    security::SecurityStatus::wrong_session,   security::SecurityStatus::unknown_key,
    security::SecurityStatus::replayed,        security::SecurityStatus::too_old,
    security::SecurityStatus::bad_mac,         security::SecurityStatus::truncated,
};

[[noreturn]] void refuse_unauthenticated(const HrtcConfig& c) {
  throw telementor::ConfigError(
      c.source, 0, 0, "network.key_file",
      "network.authenticate is true but no key file is set. Make a session key with `telementor keygen -o site.key` (mode 0600), copy it to the other site over a "
      "trusted channel, then set network.key_file: site.key in both configs or pass --key-file site.key; "
      "`telementor pair` makes a fresh key per run by itself. Only on a trusted test network: "
      "network.authenticate: false.");
}

// The link stack (link/stack.hpp: UDP socket ← optional egress emulator ← authenticator)
// under the haptic channel on its own thread.
class UdpSiteLink final : public SiteLink {
 public:
  UdpSiteLink(const HrtcConfig& c, const core::Clock& clock) {
    if (c.network.authenticate && c.network.key_file.empty()) refuse_unauthenticated(c);
    std::optional<security::SessionKey> key;
    if (c.network.authenticate) {
      try {
        key = security::load_key_file(c.network.key_file);
      } catch (const telementor::KeyFileError& e) {
        throw telementor::KeyFileError(std::string("network.key_file: ") + e.what() + " (make a key with `telementor keygen -o FILE`)",
                           e.file(), e.line());
      }
      fingerprint_ = security::key_fingerprint(*key);
    }
    link::LinkStackOptions o = link_stack_options(c, key);
    link::AsioUdpConfig& u = o.udp.emplace();
    u.local = core::Endpoint::parse(c.network.local);
    u.peer = core::Endpoint::parse(c.network.peer);
    // Received samples are stamped on this thread: starved, it stamps them late, the
    // measured delay (and T_d^max with it) balloons and the playout stalls. Real-time, just
    // below the servo, when the servo is.
    u.realtime_priority = c.servo.thread.realtime ? std::max(1, c.servo.thread.priority - 10) : 0;
    // The channel thread reads the socket itself: one hand-off (and one thread to starve)
    // less between a datagram and its playout slot (tools/bench/link_bench).
    u.receive = link::AsioUdpConfig::Receive::caller;
    stack_ = std::make_unique<link::LinkStack>(o, clock);
    session_id_ = c.network.session_id;
    key_id_ = c.network.key_id;
    link::HapticLinkConfig lc = haptic_link_config(c);
    // The channel thread feeds the servo its playout frames every T_s: starved by other
    // work it hands over stale, jerky states, so it runs real-time just below the servo.
    lc.realtime_priority = c.servo.thread.realtime ? std::max(1, c.servo.thread.priority - 10) : 0;
    link_ = std::make_unique<link::HapticLink>(stack_->top(), clock, lc, stack_->doorbell());
  }
  ~UdpSiteLink() override { stop(); }

  link::RemoteLink& remote_link() noexcept override { return *link_; }
  void start() override { link_->start(); }
  void stop() noexcept override { link_->stop(); }
  // Called from the main thread only: HapticLink::status() serves one monitoring thread.
  [[nodiscard]] core::LinkState status() noexcept override { return link_->status().state; }
  [[nodiscard]] LinkHealth health() noexcept override {
    const link::ChannelStatus s = link_->status();
    return {s.state, core::to_seconds(s.max_delay) * 1e3, core::to_seconds(s.jitter) * 1e3};
  }
  [[nodiscard]] nlohmann::ordered_json stats_json() override {
    const link::ChannelStatus s = link_->status();
    const link::ChannelCounters& k = s.counters;
    const link::JitterCounters& j = k.samples;
    nlohmann::ordered_json o = {
        {"state", core::to_string(s.state)},
        {"max_delay_ms", core::to_ms(s.max_delay)},
        {"rtt_ms", core::to_ms(s.rtt)},
        {"jitter_ms", core::to_ms(s.jitter)},
        {"clock_offset_ms", core::to_ms(s.clock_offset)},
        {"clock_offset_valid", s.clock_offset_valid},
        {"sync_samples", k.sync_samples},
        {"sync_rejected", k.sync_rejected},
        {"clock_steps", j.clock_steps},
        {"max_delay_changes", j.max_delay_changes},
        {"down_events", j.down_events},
        {"local_stalls", k.local_stalls},
        {"longest_stall_ms", core::to_ms(k.longest_stall)},
        {"sync_unanswered_after_stall", k.sync_unanswered_after_stall},
        {"starving_samples_sent", k.starving_samples_sent},  // our samples saying our playout starves
        {"peer_starving_samples", k.peer_starving_samples},  // the peer's saying so of its own
        {"samples_sent", k.samples_sent},
        {"datagrams_sent", k.datagrams_sent},
        {"send_failures", k.send_failures},
        {"datagrams_received", k.datagrams_received},
        {"malformed", k.malformed},
        {"rejected", k.rejected},
        {"hellos_received", k.hellos_received},
        {"byes_received", k.byes_received},
        {"state_changes", k.state_changes},
        {"time_down_s", core::to_seconds(k.time_down)},
        {"dropped_pushes", link_->dropped_pushes()},
        {"outbox_refused", link_->outbox_refused()},
        {"outbox_restamped", link_->outbox_restamped()},
        // The jitter buffer's own books (JitterCounters: received = unique + duplicate +
        // too_old; unique = played + late - too_old + idle + overrun + cleared + buffered), so
        // a test balances them exactly; sent - (unique + lost) is what this side never saw.
        {"samples",
         {{"received", j.received}, {"unique", j.unique}, {"duplicate", j.duplicate}, {"late", j.late},
          {"too_old", j.too_old}, {"idle", j.idle}, {"overrun", j.overrun}, {"cleared", j.cleared},
          {"buffered", j.buffered}, {"played", j.played}, {"concealed", j.concealed}, {"lost", j.lost()},
          {"sequence_restarts", j.sequence_restarts}, {"rescheduled", j.rescheduled}}}};
    const link::LinkStackCounters layers = stack_->counters();
    const link::UdpCounters& u = *layers.udp;
    o["udp"] = {{"received", u.received},         {"foreign", u.foreign},
                {"ring_overflow", u.ring_overflow}, {"truncated", u.truncated},
                {"receive_errors", u.receive_errors}, {"sent", u.sent},
                {"send_would_block", u.send_would_block}, {"send_errors", u.send_errors},
                {"receive_batches", u.receive_batches}, {"kernel_stamped", u.kernel_stamped},
                {"stamp_fallbacks", u.stamp_fallbacks}};
    o["security"] = security_json(u, layers.security);
    if (layers.netem) {  // read after stop(): the emulator belongs to the channel thread
      const netem::Tally& t = *layers.netem;
      o["netem"] = {{"submitted", t.submitted}, {"dropped", t.dropped},         {"delivered", t.delivered},
                    {"duplicated", t.duplicated}, {"reordered", t.reordered}};
    }
    return o;
  }

  [[nodiscard]] std::string security_text() override {
    const link::LinkStackCounters layers = stack_->counters();
    const link::UdpCounters& u = *layers.udp;
    std::ostringstream o;
    if (layers.security) {
      const security::SecurityCounters& k = *layers.security;
      o << "security: session " << session_id_ << ", key " << fingerprint_ << "; sealed " << k.sealed << ", accepted "
        << k.accepted << ", dropped " << k.dropped() + u.foreign;
      const char* sep = " (";
      for (security::SecurityStatus r : kDropReasons) {
        const std::uint64_t n = k.count(r) + (r == security::SecurityStatus::unknown_address ? u.foreign : 0);
        if (n == 0) continue;
        o << sep << security::to_string(r) << " " << n;
        sep = ", ";
      }
      if (*sep == ',') o << ")";
      return o.str();
    }
    o << "security: NOT authenticated (network.authenticate: false); foreign datagrams dropped " << u.foreign;
    return o.str();
  }

 private:
  // Receive-side drops by reason. unknown_address also counts what the socket itself turned
  // away (datagrams from anyone but the configured peer never reach the authenticator).
  [[nodiscard]] nlohmann::ordered_json security_json(const link::UdpCounters& u,
                                                     const std::optional<security::SecurityCounters>& sk) const {
    if (!sk) {
      return {{"authenticate", false}, {"session_id", session_id_}, {"dropped_by_reason", {{"unknown_address", u.foreign}}}};
    }
    const security::SecurityCounters& k = *sk;
    nlohmann::ordered_json by_reason = nlohmann::ordered_json::object();
    for (security::SecurityStatus r : kDropReasons) {
      by_reason[security::to_string(r)] = k.count(r) + (r == security::SecurityStatus::unknown_address ? u.foreign : 0);
    }
    return {{"authenticate", true},
            {"session_id", session_id_},
            {"key_id", key_id_},
            {"key_fingerprint", fingerprint_},
            {"sealed", k.sealed},
            {"accepted", k.accepted},
            {"dropped", k.dropped() + u.foreign},
            {"dropped_by_reason", std::move(by_reason)},
            {"send_refused",
             {{"payload_too_large", k.count(security::SecurityStatus::payload_too_large)},
              {"buffer_too_small", k.count(security::SecurityStatus::buffer_too_small)},
              {"sequence_exhausted", k.count(security::SecurityStatus::sequence_exhausted)}}}};
  }

  std::unique_ptr<link::LinkStack> stack_;
  std::string fingerprint_;
  std::uint32_t session_id_ = 0;
  std::uint32_t key_id_ = 0;
  std::unique_ptr<link::HapticLink> link_;
};

}  // namespace

std::unique_ptr<SiteLink> make_site_link(const HrtcConfig& config, const core::Clock& clock, bool solo) {
  if (solo) {
    auto link = std::make_unique<SoloLink>();
    link->remote_link().set_method(config.predictor.config.method);
    return link;
  }
  return std::make_unique<UdpSiteLink>(config, clock);
}

}  // namespace telementor::hrtc
