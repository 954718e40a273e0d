#pragma once
// One site's end of the haptic channel (Appendix C.2 item 2 and 4, C.4), over any
// DatagramTransport and driven by explicit time, so exactly this code runs
//  (a) in simulated time: MemoryTransport + netem::NetemTransport, a SimulatedClock, and a
//      driver that calls poll() at next_event_time() (the offline delay-sweep experiment), and
//  (b) in real time: AsioUdpTransport on the channel thread of HapticLink (haptic_link.hpp).
//
// What it does per poll(now): receive every waiting datagram, decode + validate it (refused
// ones are counted by reason, never passed on), answer hellos and clock-sync requests, feed
// samples to the jitter buffer, send due hellos / sync requests / status reports, and play out
// every slot due at `now` to the PlayoutSink.
//
// Session life: handshaking (hellos + fast clock sync) → up once the peer's hello was seen
// and the clock offset is known → down when the jitter buffer times out (Case II) or the
// peer says bye; from down only a fresh hello from the peer (then sync) brings it back up.
//
// Real-time safety: after construction every member is noexcept and allocation-free. Not
// thread-safe: one thread (the channel thread or the simulation) owns it.

#include <array>
#include <cstdint>
#include <functional>

#include "telementor/core/role.hpp"
#include "telementor/core/link_state.hpp"
#include "telementor/core/clock.hpp"
#include "telementor/core/histogram.hpp"
#include "telementor/link/clock_sync.hpp"
#include "telementor/link/jitter_buffer.hpp"
#include "telementor/link/link_codec.hpp"
#include "telementor/link/link_stats.hpp"
#include "telementor/core/transport.hpp"

namespace telementor::link {


struct HapticChannelConfig {
  core::Role role = core::Role::mentor;                          ///< this site; the peer is core::peer_of(role)
  std::uint64_t session_id = 1;                      ///< both sites must agree
  core::Nanos sample_period{std::chrono::milliseconds(1)}; ///< T_s (the servo rate)
  core::Nanos hello_interval{std::chrono::milliseconds(100)};  ///< while not up
  core::Nanos status_interval{std::chrono::seconds(1)};        ///< StatusReport to the peer
  /// Clock-sync exchanges needed before the link comes up: playout is scheduled with the
  /// offset, and one exchange alone can be off by half the jitter.
  std::uint64_t min_sync_samples = 8;
  /// A poll() this much later than the channel's own next_event_time() means this process
  /// (or at least the polling thread) did not run: a SIGSTOP, a swapped-out or starved host.
  /// The link is then declared down at once (its playout is as stale as the gap, and the
  /// peer has seen us silent that long) and comes back through a fresh handshake, with the
  /// backlog that waited in the socket kept out of the delay measurement
  /// (JitterBuffer::on_local_stall). 0 = the Case II timeout, M·T_s.
  core::Nanos local_stall_threshold{0};
  /// Playout starvation (issue 19): when at least this share of the last
  /// PlayoutStarvation::kFrames playout frames were starved, or the link fell down after
  /// being up, every sample we send carries sample_flags::kPlayoutStarving (and the share,
  /// SampleMessage::starved_permille), so the peer, whose state we no longer track, eases
  /// its guiding force off. In (0, 1]. Loss the link is meant to ride stays below the default:
  /// random loss of a few % (mean 3 of 64 frames at 5 %), and Gilbert-Elliott bursts of 30 %
  /// (tests/integration/faults_test.cpp; at 25 % both sites there eased off often enough that
  /// the trainee was no longer guided on most ticks); losing most of the peer's samples does not.
  double starving_share = 0.5;
  /// A frame released more than this after its due time counts as starved (the channel
  /// thread fell behind). 0 = 2·sample_period.
  core::Nanos starving_late_slack{0};
  JitterBufferConfig jitter;                         ///< jitter.sample_period is set to sample_period
  ClockSyncConfig clock_sync;
  ValidationLimits limits;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Every counter of one site's channel, exact. Plain data (copyable snapshot).
struct ChannelCounters {
  // Send side.
  std::uint64_t samples_sent = 0;      ///< samples the transport accepted
  std::uint64_t datagrams_sent = 0;    ///< all kinds
  std::uint64_t send_failures = 0;     ///< the transport refused (would_block, io_error, ...)
  // Receive side.
  std::uint64_t datagrams_received = 0;  ///< everything the transport handed us
  std::uint64_t malformed = 0;           ///< unreadable (RejectCounters::malformed)
  std::uint64_t rejected = 0;            ///< readable but refused (RejectCounters::rejected)
  RejectCounters reject_reasons;
  JitterCounters samples;                ///< received/unique/duplicate/reordered/late/lost/...
  std::uint64_t sync_requests_sent = 0, sync_replies_sent = 0, sync_samples = 0, sync_rejected = 0;
  std::uint64_t hellos_sent = 0, hellos_received = 0, byes_received = 0, status_received = 0;
  std::uint64_t state_changes = 0;
  core::Nanos time_down{0};                    ///< total time in the down state
  /// Polls later than local_stall_threshold past their due time (our own stalls) and the
  /// longest such lateness.
  std::uint64_t local_stalls = 0;
  core::Nanos longest_stall{0};
  /// Sync requests left unanswered because they were read within the delay guard after one
  /// of our stalls: their arrival stamp t2 would be the resume, not the arrival, and the
  /// peer would take the stall for a clock step (T_d^max back to its start value).
  std::uint64_t sync_unanswered_after_stall = 0;
  /// Samples we sent flagged kPlayoutStarving; accepted samples the peer sent so flagged.
  std::uint64_t starving_samples_sent = 0;
  std::uint64_t peer_starving_samples = 0;
};

/// A consistent view of the channel for reports and the servo (copyable, fixed size).
struct ChannelStatus {
  core::LinkState state = core::LinkState::handshaking;
  core::Nanos max_delay{0};           ///< T_d^max in use
  core::Nanos clock_offset{0};        ///< remote - local estimate
  bool clock_offset_valid = false;
  core::Nanos rtt{0};                 ///< smallest rtt in the clock-sync window
  core::DurationSummary one_way_delay;   ///< of first copies of samples
  core::Nanos jitter{0};                 ///< RFC 3550
  core::DurationSummary playout_error;   ///< release - due
  ChannelCounters counters;
  StatusMessage peer_report;       ///< the peer's last StatusReport (its view of our samples)
  bool have_peer_report = false;
  bool starving = false;                  ///< what our samples say now (HapticChannel::starving)
  std::uint32_t starved_permille = 0;     ///< of our recent playout frames
  bool peer_starving = false;             ///< what the peer's newest sample said
  std::uint32_t peer_starved_permille = 0;
};

class HapticChannel {
 public:
  /// `sink` (optional) gets every playout frame and event, on the polling thread.
  HapticChannel(core::DatagramTransport& transport, StatePredictor& predictor, const HapticChannelConfig& config,
                PlayoutSink* sink = nullptr);

  /// Sends one local device state sampled at local time `now` (stamped as its send time).
  /// Assigns the next sequence number. Returns the transport's status.
  std::error_code send_sample(core::Nanos now, const MotionState& state, const Vec3& force_n = Vec3::Zero(),
                              std::uint32_t flags = 0, const PortEnergy& energy = {}) noexcept;
  /// The peer's input-energy books as they arrived in accepted samples (any order, any loss).
  [[nodiscard]] const RemoteEnergyBooks& remote_energy() const noexcept { return remote_energy_; }

  /// Does everything due at `now` (see the file comment).
  void poll(core::Nanos now) noexcept;

  /// When poll() next has timed work: a playout slot, a hello / sync / status timer, or the
  /// transport's next_event_time() (an emulator's release). Nanos::max() when none.
  [[nodiscard]] core::Nanos next_event_time() const noexcept;

  /// Tells the peer we are leaving (Bye with our last sequence). Idempotent.
  void send_bye(core::Nanos now) noexcept;

  [[nodiscard]] core::LinkState state() const noexcept { return state_; }
  [[nodiscard]] ChannelStatus status(core::Nanos now) const noexcept;
  [[nodiscard]] const ChannelCounters& counters() const noexcept;
  [[nodiscard]] const JitterBuffer& jitter_buffer() const noexcept { return jitter_; }
  [[nodiscard]] const ClockSync& clock_sync() const noexcept { return sync_; }
  [[nodiscard]] const HapticChannelConfig& config() const noexcept { return config_; }
  [[nodiscard]] std::uint64_t last_sequence_sent() const noexcept { return next_sequence_ - 1; }
  /// Samples are sent by someone else (HapticLink with SendThread::servo): the last sequence
  /// they used, so the bye carries it. Same thread as poll().
  void set_last_sequence_sent(std::uint64_t sequence) noexcept { next_sequence_ = sequence + 1; }
  /// Whether our playout of the peer is starving, as of the last poll(): at least
  /// starving_share of the last PlayoutStarvation::kFrames frames starved; or, once the
  /// link has been up, it is not up, or up again but no frame played yet; or no frame for
  /// T_d^max + kFrames periods. What the samples we send now say.
  [[nodiscard]] bool starving() const noexcept { return starving_; }
  /// Of our last playout frames, the share starved, per mille (1000 while not up after
  /// having been up, or without frames).
  [[nodiscard]] std::uint32_t starved_permille() const noexcept { return starved_permille_; }
  /// What the peer's newest accepted sample said of its playout of ours (false when the
  /// link is not up, or the peer is an older build that never says).
  [[nodiscard]] bool peer_starving() const noexcept { return peer_starving_; }
  [[nodiscard]] std::uint32_t peer_starved_permille() const noexcept { return peer_starved_permille_; }

 private:
  struct SinkAdapter final : PlayoutSink {
    HapticChannel* self = nullptr;
    void on_frame(const PlayoutFrame& f) noexcept override;
    void on_max_delay_changed(core::Nanos old_value, core::Nanos new_value, core::Nanos now) noexcept override;
    void on_link_down(core::Nanos now) noexcept override;
  };
  static HapticChannelConfig normalized(HapticChannelConfig c);
  bool send_message(MessageKind kind) noexcept;  // encodes message_ (kind set) and sends
  void handle(const Message& m, const core::DatagramInfo& info, core::Nanos now) noexcept;
  void set_state(core::LinkState s, core::Nanos now) noexcept;
  void maybe_come_up(core::Nanos now) noexcept;
  void run_timers(core::Nanos now) noexcept;
  void go_down(core::Nanos now) noexcept;  // after the jitter buffer has stopped: handshake anew
  [[nodiscard]] core::Nanos stall_threshold() const noexcept;
  void note_peer_sample(const SampleMessage& s) noexcept;
  void update_starving(core::Nanos now) noexcept;

  HapticChannelConfig config_;
  core::DatagramTransport& transport_;
  Encoder encoder_;
  Decoder decoder_;
  ClockSync sync_;
  JitterBuffer jitter_;
  SinkAdapter adapter_;
  PlayoutSink* user_sink_;

  Message message_;  // reused for every outgoing datagram
  Message incoming_;
  RemoteEnergyBooks remote_energy_;
  std::array<std::byte, core::kMaxDatagramBytes> tx_buffer_{};
  std::array<std::byte, core::kMaxDatagramBytes> rx_buffer_{};

  core::LinkState state_ = core::LinkState::handshaking;
  core::Nanos state_since_{0};
  bool peer_hello_seen_ = false;
  std::uint64_t sync_samples_ = 0;  // since the last reset
  bool bye_sent_ = false;
  std::uint64_t next_sequence_ = 1;
  core::Nanos poll_due_{core::Nanos::max()};  // when the next poll() was due (max: no poll yet)
  core::Nanos stall_guard_until_{core::Nanos::min()};  // sync requests read before this are not answered
  core::Nanos next_hello_{core::Nanos::min()};
  core::Nanos next_status_{core::Nanos::min()};
  StatusMessage peer_report_;
  bool have_peer_report_ = false;
  PlayoutStarvation starvation_;  // of our playout frames since the link last came up
  bool was_up_ = false;           // the link has been up (a later down is starvation, not a start)
  core::Nanos last_frame_{0};     // release of our newest playout frame, or when the link came up
  bool fed_since_up_ = false;     // a frame was played since the link last came up
  bool rejoined_ = false;         // that come-up followed a down
  bool starving_ = false;
  std::uint32_t starved_permille_ = 0;
  bool peer_starving_ = false;
  std::uint32_t peer_starved_permille_ = 0;
  std::uint64_t peer_flags_sequence_ = 0;  // the sample the peer's flags above came from
  mutable ChannelCounters counters_;
};

}  // namespace telementor::link
