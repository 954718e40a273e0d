#pragma once
// The receive side's jitter buffer and delay compensation (Appendix C.4, after Caradima).
//
// Every sample k sent at remote time s_k is played out at local time
//     due_k = s_k - offset + T_d^max        (offset = remote - local, from ClockSync)
// carrying the remote state predicted to remote time s_k + T_d^max, so the consumer sees a
// constant delay T_d^max that the prediction then cancels:
//  Case I   a sample that arrives before due_k waits in the playout buffer (out-of-order
//           arrivals are put back in sequence order) and is fed to the predictor at due_k;
//  Case II  no sample: each missing slot is extrapolated from the last observed state; once
//           the newest sample is more than M·T_s past its own due time the link is declared
//           down: the sink is told, the buffer and predictor are cleared, and playout stays
//           stopped until start() is called again (after a fresh handshake);
//  Case III gaps from loss are filled as in Case II; a sample arriving after due_k is
//           discarded and counted as late.
// T_d^max is preset (= N·T_s) or measured online: the configured percentile of the one-way
// delay over a sliding window plus a margin, rounded up to whole sample periods, changed
// only when it must grow (at once, and looked at as soon as samples turn late: the output
// pauses, the rest is in time) or can shrink by more
// than the hysteresis (slewed one shrink_step ≤ T_s per shrink_step_interval, so a shrink never
// releases a frame more than one step after its due time); each change is reported to the
// sink and counted.
//
// Pure logic driven by explicit times (Nanos now); single-threaded; noexcept and
// allocation-free after construction, so it runs unchanged in simulated and real time.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/core/histogram.hpp"
#include "telementor/link/link_codec.hpp"
#include "telementor/link/link_stats.hpp"
#include "telementor/link/state_predictor.hpp"

namespace telementor::link {

enum class DelayBudgetMode : std::uint8_t { preset, measured };

struct JitterBufferConfig {
  core::Nanos sample_period{std::chrono::milliseconds(1)};       ///< T_s
  DelayBudgetMode mode = DelayBudgetMode::measured;
  /// T_d^max in preset mode, and the starting value in measured mode (rounded up to N·T_s).
  core::Nanos preset_max_delay{std::chrono::milliseconds(100)};
  double percentile = 0.99;                                ///< measured mode: delay quantile
  core::Nanos margin{std::chrono::milliseconds(3)};              ///< added to the quantile
  core::Nanos hysteresis{std::chrono::milliseconds(5)};          ///< shrink only by more than this
  std::size_t window = 2000;                               ///< one-way delays in the window
  std::size_t min_samples = 200;                           ///< before the first measured value
  core::Nanos update_interval{std::chrono::milliseconds(250)};   ///< how often to re-evaluate
  /// A shrink lowers T_d^max by this (capped at T_s) once per shrink_step_interval: the frame
  /// whose due time a step pulls into the past is released at most one step late, so small
  /// steps keep the playout timing error small (the default rate is 50 ms of budget per s).
  core::Nanos shrink_step{std::chrono::microseconds(250)};
  core::Nanos shrink_step_interval{std::chrono::milliseconds(5)};
  /// How fast the scheduling clock offset may follow the clock-sync estimate, per second.
  core::Nanos offset_slew_per_s{std::chrono::milliseconds(20)};
  /// A clock-sync estimate that jumps by more than this from the previous one is a clock
  /// step (the peer's or our own clock was stepped), not drift: slewing would take
  /// step / offset_slew_per_s (50 s for 1 s) with playout that far off. Instead playout
  /// restarts on the new offset, the delay window (measured against the old one) is cleared
  /// and T_d^max returns to its start value; counted in JitterCounters::clock_steps.
  /// 0 = never step.
  core::Nanos offset_step_threshold{std::chrono::milliseconds(100)};
  core::Nanos min_max_delay{std::chrono::milliseconds(1)};       ///< clamp of T_d^max
  core::Nanos max_max_delay{std::chrono::seconds(1)};
  int max_missing_steps = 50;                              ///< M (Case II)
  std::size_t capacity = 4096;  ///< playout slots; must cover (max_max_delay + M·T_s) / T_s
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// What one playout slot delivers to the consumer.
struct PlayoutFrame {
  enum class Source : std::uint8_t { received, concealed };
  /// The sample's sequence; for a concealed slot the one expected there, an estimate like
  /// send_time. After a reschedule (JitterCounters::rescheduled) the received frames repeat
  /// the sequences of the concealed frames just before them; send_time still only grows.
  std::uint64_t sequence = 0;
  Source source = Source::received;
  core::Nanos send_time{0};      ///< remote clock: the sample's stamp (estimated for concealed slots)
  core::Nanos due_time{0};       ///< local clock: send_time - offset + T_d^max
  core::Nanos release_time{0};   ///< local clock: when advance() released it (>= due_time)
  core::Nanos max_delay{0};      ///< T_d^max used
  core::Nanos one_way_delay{0};  ///< received: arrival - (send - offset); concealed: 0
  MotionState state;       ///< remote state predicted to send_time + max_delay (remote clock)
  /// The newest sample played out so far as it was received, before prediction (this
  /// frame's own sample when received; the last one before it when concealed), and when the
  /// peer sent it on OUR clock (its send_time - clock offset). What the link delivered, not
  /// what it predicts: the VE station shows both (issue 18).
  MotionState received_state;
  core::Nanos received_sent_local{0};
  Vec3 force_n = Vec3::Zero();  ///< of the newest observed sample
  std::uint32_t flags = 0;
};

/// Receives the buffer's output. Called from advance(); must be real-time safe.
class PlayoutSink {
 public:
  virtual ~PlayoutSink() = default;
  virtual void on_frame(const PlayoutFrame& frame) noexcept = 0;
  virtual void on_max_delay_changed(core::Nanos old_value, core::Nanos new_value, core::Nanos now) noexcept {
    (void)old_value, (void)new_value, (void)now;
  }
  /// Case II timeout: the buffer has been cleared and playout stopped.
  virtual void on_link_down(core::Nanos now) noexcept { (void)now; }
  /// A sample passed the codec and was handed to the buffer (HapticChannel calls this; the
  /// JitterBuffer itself does not). For instrumentation: latency up to "playout-ready".
  virtual void on_sample_received(const SampleMessage& sample, core::Nanos rx_time) noexcept {
    (void)sample, (void)rx_time;
  }
};

/// Receive-side counters, exact. Duplicates and late samples are in `received` too. Every
/// unique sample has exactly one fate, so the books balance at any instant:
/// unique == played + (late - too_old) + idle + overrun + cleared + buffered, and
/// received == unique + duplicate + too_old.
struct JitterCounters {
  std::uint64_t received = 0;   ///< sample datagrams that passed the codec
  std::uint64_t unique = 0;     ///< distinct sequence numbers among them
  std::uint64_t duplicate = 0;  ///< copies of a sequence already received
  std::uint64_t reordered = 0;  ///< arrived after a higher sequence (whether or not in time)
  std::uint64_t late = 0;       ///< arrived after its playout time (discarded), too_old included
  /// Of late: so far below the highest sequence that a duplicate cannot be told from a first
  /// copy (neither unique nor duplicate).
  std::uint64_t too_old = 0;
  std::uint64_t overrun = 0;    ///< too far ahead for the buffer (discarded)
  std::uint64_t idle = 0;       ///< arrived while playout was stopped (not played)
  /// Buffered, then discarded unplayed when playout was cleared (stop, a bye, a Case II
  /// timeout, a restart, a clock step).
  std::uint64_t cleared = 0;
  std::uint64_t played = 0;     ///< frames released from received samples
  /// Not a count of events: the samples waiting in the buffer now (0 once cleared).
  std::uint64_t buffered = 0;
  std::uint64_t concealed = 0;  ///< frames filled by extrapolation (Case II/III)
  std::uint64_t first_sequence = 0, highest_sequence = 0;
  std::uint64_t max_delay_changes = 0;
  std::uint64_t down_events = 0;
  std::uint64_t clock_steps = 0;  ///< clock-sync estimate jumps beyond offset_step_threshold
  std::uint64_t local_stalls = 0; ///< our own process stalled (on_local_stall)
  /// Times the peer's numbering started again below what we had seen (a restarted sender):
  /// each opens a new sequence space; what was lost in the old ones is kept in lost_before.
  std::uint64_t sequence_restarts = 0;
  /// Times a sample whose slot had been concealed turned out to be sent after every frame
  /// released so far, and still in time: the sender skipped ticks (a stalled host) while its
  /// sequence numbers ran on, so the concealed slots' send times, estimated from the
  /// sequence, ran ahead of the real ones. Playout restarts its sequence count at that sample
  /// (played, not late); without it every later sample would be late until Case II.
  std::uint64_t rescheduled = 0;
  std::uint64_t lost_before = 0;    ///< lost in earlier sequence spaces
  std::uint64_t unique_before = 0;  ///< unique in earlier sequence spaces
  /// Sequences in [first, highest] never received (trailing losses count once the highest
  /// sent sequence is known, see note_last_sent()), over every sequence space.
  [[nodiscard]] std::uint64_t lost() const noexcept {
    if (highest_sequence == 0) return lost_before;
    const std::uint64_t span = highest_sequence - first_sequence + 1;
    const std::uint64_t here = unique - unique_before;
    return lost_before + (span > here ? span - here : 0);
  }
};

class JitterBuffer {
 public:
  JitterBuffer(const JitterBufferConfig& config, StatePredictor& predictor);

  /// Starts (or restarts) playout: samples from now on are scheduled. Clears the buffer.
  void start(core::Nanos now) noexcept;
  /// Stops playout and clears the buffer and predictor (as on a Case II timeout, unreported).
  void stop() noexcept;
  /// This process did not run for a while (the channel saw its own gap, see
  /// HapticChannelConfig::local_stall_threshold): stops playout as stop() does, and measures
  /// no delay for kStallDelayGuard. What waited in the socket during the stall is read now,
  /// stamped now: its "delay" is the stall, not the network, and would drag the window's
  /// quantile (and T_d^max) up to the stall's length for a window's worth of samples. The
  /// window itself is kept, so T_d^max stays what the network asked for. Counted in
  /// JitterCounters::local_stalls.
  void on_local_stall(core::Nanos now) noexcept;
  /// How long after a local stall no delay is measured: the backlog is drained in a few
  /// polls (milliseconds); the re-handshake that follows takes longer than this anyway.
  static constexpr core::Nanos kStallDelayGuard{std::chrono::milliseconds(250)};
  [[nodiscard]] bool playing() const noexcept { return playout_ != Playout::stopped; }

  /// The clock-sync estimate (remote - local). Delays are measured with it at once; the
  /// offset that schedules playout follows it at most offset_slew_per_s (jumps only while
  /// nothing is scheduled), so estimate updates never shift a due time by more than a sliver.
  /// A jump beyond offset_step_threshold is a clock step (see there), handled in advance().
  void set_clock_offset(core::Nanos remote_minus_local) noexcept;
  /// Whether set_clock_offset has been given a real estimate (delays are measured only then).
  void set_clock_offset_valid(bool valid) noexcept { offset_valid_ = valid; }

  enum class Arrival : std::uint8_t { buffered, duplicate, late, overrun, idle };
  /// One sample that passed the codec, arrived at local time rx_time.
  Arrival on_sample(const SampleMessage& sample, core::Nanos rx_time) noexcept;

  /// The highest sequence the sender sent (from its Bye): trailing losses become countable.
  void note_last_sent(std::uint64_t sequence) noexcept;

  /// Releases every slot due at or before now to the sink (and handles the Case II timeout).
  void advance(core::Nanos now, PlayoutSink& sink) noexcept;
  /// Local time of the next slot or timeout; Nanos::max() when nothing is scheduled.
  [[nodiscard]] core::Nanos next_due() const noexcept;

  [[nodiscard]] core::Nanos max_delay() const noexcept { return max_delay_; }
  [[nodiscard]] const JitterCounters& counters() const noexcept { return counters_; }
  /// One-way delays of first copies (arrival - (send - offset)); only while the offset is valid.
  [[nodiscard]] const core::DurationHistogram& delay() const noexcept { return delay_; }
  /// release_time - due_time of every released frame.
  [[nodiscard]] const core::DurationHistogram& playout_error() const noexcept { return playout_error_; }
  [[nodiscard]] const InterarrivalJitter& jitter() const noexcept { return jitter_; }
  [[nodiscard]] const JitterBufferConfig& config() const noexcept { return config_; }

 private:
  struct Slot {
    std::uint64_t sequence = 0;  // 0 = empty
    SampleMessage sample;
    core::Nanos rx_time{0};
  };
  [[nodiscard]] core::Nanos round_up_to_period(core::Nanos d) const noexcept;
  [[nodiscard]] core::Nanos due_of_send(core::Nanos send_time) const noexcept { return send_time - offset_ + max_delay_; }
  [[nodiscard]] core::Nanos next_send_time() const noexcept;  // of next_sequence_, actual or estimated
  [[nodiscard]] bool seen(std::uint64_t seq) const noexcept;
  void mark_seen(std::uint64_t seq) noexcept;
  void new_sequence_space() noexcept;
  void advance_highest(std::uint64_t sequence) noexcept;
  void update_max_delay(core::Nanos now, PlayoutSink& sink) noexcept;
  [[nodiscard]] double relative_seconds(core::Nanos send_time) const noexcept;
  void clear_playout() noexcept;
  void slew_offset(core::Nanos now) noexcept;

  JitterBufferConfig config_;
  StatePredictor& predictor_;
  std::vector<Slot> slots_;
  // Duplicate detection: one bit per sequence over the last kSeenBits sequences.
  static constexpr std::uint64_t kSeenBits = 1 << 16;
  /// A first sample this far below the highest seen after the link came back: a restart.
  static constexpr std::uint64_t kRestartRegression = 1024;
  std::vector<std::uint64_t> seen_bits_;

  // Where playout is. start() → waiting; the first sample → scheduled (it fixes the
  // sequence count, the send-time reference and the predictor's epoch); the first frame
  // released → releasing; stop(), a Case II timeout → stopped; clear_playout() (a clock
  // step, a restart) → back to waiting if playing.
  enum class Playout : std::uint8_t {
    stopped,    // samples are counted idle, nothing is scheduled
    waiting,    // playing, no sample scheduled yet
    scheduled,  // samples scheduled, no frame released yet (an earlier first arrival may still restart the count)
    releasing,  // frames released: the time line is fixed
  };
  Playout playout_ = Playout::stopped;
  [[nodiscard]] bool scheduling() const noexcept { return playout_ == Playout::scheduled || playout_ == Playout::releasing; }

  // Flags orthogonal to the playout state (each is its own fact, set and cleared apart):
  bool check_sequence_space_ = false;  // set by start()/stop(): is the next first sample's peer numbering from scratch?
  bool offset_valid_ = false;  // the clock-sync estimate is real (delays are measured only then)
  bool have_offset_ = false;   // offset_target_ holds an estimate (kept across link downs)
  bool step_pending_ = false;  // a clock step to act on in the next advance()
  core::Nanos last_released_send_{0};    // send time (actual or estimated) of the last frame released
  std::uint64_t next_sequence_ = 0;
  core::Nanos reference_send_{0};        // send time of reference_sequence_ (last observed)
  std::uint64_t reference_sequence_ = 0;
  core::Nanos newest_send_{0};           // newest buffered/played sample's send time
  core::Nanos epoch_{0};                 // send-time origin for the predictor's seconds (while scheduling())
  core::Nanos offset_{0};         // schedules playout (slewed)
  core::Nanos offset_target_{0};  // the latest estimate (measures delays)
  core::Nanos last_slew_{core::Nanos::min()};
  core::Nanos delay_guard_until_{core::Nanos::min()};  // no delays measured before (straddling a step)
  core::Nanos max_delay_{0};
  core::Nanos next_budget_update_{core::Nanos::min()};
  bool grow_check_ = false;  // a sample was late since the last look at the budget
  core::Nanos next_grow_check_{core::Nanos::min()};
  core::Nanos shrink_target_{core::Nanos::max()};
  core::Nanos next_shrink_step_{core::Nanos::min()};
  SampleMessage last_observed_;

  JitterCounters counters_;
  core::DurationHistogram delay_;
  core::DurationHistogram playout_error_;
  SlidingWindow delay_window_;
  InterarrivalJitter jitter_;
};

}  // namespace telementor::link
