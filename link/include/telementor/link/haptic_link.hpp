#pragma once
// The haptic link in real time: a HapticChannel on its own channel thread, with the
// servo-facing RemoteLink API on top.
//
//   servo thread (1 kHz)                         channel thread
//   --------------------                         --------------
//   push_local(now, state) / push(sample) ──► spsc_queue ──► HapticChannel::send_sample
//                                                            HapticChannel::poll(now):
//                                                              receive, sync, hello, playout
//   remote(now) / latest()  ◄── triple buffer ◄── newest frame + state + T_d^max + counters
//
// Servo-side calls (push_local, push, remote, latest, set_method, method) are noexcept,
// lock-free, allocation-free and do no I/O: one boost::lockfree::spsc_queue push, one
// triple-buffer swap and a copy. They may be called from ONE servo thread. push() also
// rings a doorbell so the channel thread sends at once (one futex-wake or eventfd-write
// syscall, only while that thread sleeps; none while it is polling, see wake_ahead).
//
// remote(now) returns the newest playout frame — the remote state predicted to its send
// time + T_d^max, i.e. to the frame's due time on our clock — advanced to `now` by a
// constant-jerk Taylor step of at most 2·T_s (frames come every T_s; this only bridges the
// phase between the servo tick and the playout tick). `fresh` is false for concealed
// (extrapolated, Case II/III) frames and whenever the link is not up.
//
// status() hands a full ChannelStatus (delay quantiles, playout error, all counters) to ONE
// other monitoring thread, refreshed every status_interval.
//
// The channel thread sleeps until the channel's next event (playout slot, timers, emulator
// release), a datagram (when given the transport's doorbell; with AsioUdpConfig::Receive::caller
// the kernel wakes it straight from the socket), or a servo push; with wake_ahead it wakes
// early and polls for the next one instead of paying a wake-up per event.

#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include "telementor/core/clock.hpp"
#include "telementor/core/doorbell.hpp"
#include "telementor/link/haptic_channel.hpp"
#include "telementor/link/remote_link.hpp"
#include "telementor/link/state_predictor.hpp"
#include "telementor/core/triple_buffer.hpp"

namespace telementor::link {

/// One local device state for the channel (what push() takes).
struct LocalSample {
  core::Nanos time{0};               ///< servo clock when sampled (becomes the send timestamp)
  MotionState state;           ///< mm, mm/s, mm/s², mm/s³, device frame
  Vec3 force_n = Vec3::Zero(); ///< guiding force applied locally, N
  std::uint32_t flags = 0;     ///< sample_flags bits
  PortEnergy energy{};         ///< passivity books (epoch 0: none)
};

/// What the channel thread publishes for the servo after every change.
struct RemoteSnapshot {
  core::LinkState state = core::LinkState::handshaking;
  bool have_frame = false;
  PlayoutFrame frame;          ///< newest playout frame (valid when have_frame)
  core::Nanos max_delay{0};          ///< T_d^max in use
  core::Nanos mean_delay{0};         ///< mean one-way delay so far (0 until measured)
  ChannelCounters counters;    ///< newest counters
  Vec3 remote_energy_in_mj = Vec3::Zero();  ///< HapticChannel::remote_energy() received_mj
  std::uint64_t remote_energy_samples = 0;
  bool peer_starving = false;              ///< HapticChannel::peer_starving()
  std::uint32_t peer_starved_permille = 0;
  /// Our own playout's word (HapticChannel::starving(), starved_permille()): what the servo
  /// thread's own sends (SendThread::servo) must say, as the channel's would.
  bool starving = false;
  std::uint32_t starved_permille = 0;
  std::uint64_t sequence = 0;  ///< publication number (increments per publish)
};

/// A sync request may wait this long in the servo-thread outbox and still match its reply
/// (ClockSyncConfig::transmit_restamp_tolerance under SendThread::servo): 50 servo periods at
/// 1 kHz. A servo stalled longer is a local stall (the link goes down) anyway.
inline constexpr core::Nanos kOutboxRestampTolerance{std::chrono::milliseconds(50)};

/// Which thread hands the local samples to the transport.
enum class SendThread : std::uint8_t {
  /// The channel thread: push() queues the sample and rings the doorbell (one hand-off and,
  /// while that thread sleeps, one wake-up per sample).
  channel,
  /// The servo thread itself, after its tick (after_tick()): encode, seal and a non-blocking
  /// send, no hand-off and no wake-up; libfranka's 1 kHz loop talks UDP this way. The channel
  /// thread's own datagrams (hello, clock sync, status, bye) then go through a small outbox the
  /// servo thread empties after each tick, so one thread sends, as DatagramTransport asks.
  /// A full or failing socket costs one refused send: counted (send_failures), dropped.
  /// An egress emulator below is then polled at each servo send: its releases are late by up
  /// to one servo period. Clock-sync datagrams wait up to one servo period in the outbox
  /// after they were stamped, which biases the clock offset by a few hundred µs (measured
  /// ±0.4 ms against ±0.05 ms from the channel thread, docs/realtime.md): why it is opt-in.
  /// stop() only once the servo stopped pushing (it sends the bye).
  servo,
};

struct HapticLinkConfig {
  HapticChannelConfig channel;
  predictor::RemotePredictorConfig predictor;  ///< the receive-side predictor
  /// Band limit of the compensation (BandLimitedPredictor), Hz; 0 = the predictor as is.
  double prediction_bandwidth_hz = 0.0;
  /// ... lowered on long horizons to this many cycles per horizon (0 = never lowered).
  double prediction_bandwidth_cycles = 0.0;
  std::size_t queue_capacity = 1024;           ///< servo → channel samples waiting at most
  core::Nanos max_sleep{std::chrono::milliseconds(5)};    ///< longest channel-thread sleep
  core::Nanos status_interval{std::chrono::milliseconds(100)};  ///< status() refresh period
  int realtime_priority = 0;  ///< SCHED_FIFO priority of the channel thread (0 = normal), best effort
  /// Wake-ahead (0 = off): the channel thread ends each sleep this long before its next
  /// expected event — a playout slot, a timer, or the servo's next push (one T_s after the
  /// previous one, while pushes keep coming) — and polls for it instead: a push is then sent
  /// and a slot released without paying a thread wake-up (futex + IPI + scheduler, tens of
  /// µs, far more on a loaded machine). Costs about (wake_ahead + that event's lateness) of
  /// CPU per event. Applies only while the channel thread runs under SCHED_FIFO (the
  /// realtime_priority was granted): at normal priority the polling competes with every
  /// other task for the CPU and costs more than it saves. See tools/bench/link_bench.
  core::Nanos wake_ahead{0};
  SendThread send_from = SendThread::channel;  ///< see SendThread
  /// Channel datagrams waiting for the servo (send_from servo), ~1.5 KB each, allocated at
  /// setup. 64 overflowed in `telementor pair --jitter 10ms` (the channel's datagrams come in
  /// bursts); 1024 did not. A full outbox is counted (outbox_refused, send_failures).
  std::size_t outbox_capacity = 1024;
};

class HapticLink final : public RemoteLink {
 public:
  /// `transport` and `clock` outlive the link. `wake`: a doorbell the transport rings on
  /// arrivals (AsioUdpTransport::doorbell()), or nullptr (then arrivals are noticed at the
  /// next timed event or push). `predictor`: nullptr = a RemoteStatePredictor from
  /// config.predictor. `observer` gets every playout frame and event on the channel thread.
  /// Throws std::invalid_argument on a bad config. Call start() to run.
  HapticLink(core::DatagramTransport& transport, const core::Clock& clock, const HapticLinkConfig& config,
             core::Doorbell* wake = nullptr, StatePredictor* predictor = nullptr, PlayoutSink* observer = nullptr);
  ~HapticLink() override;
  HapticLink(const HapticLink&) = delete;
  HapticLink& operator=(const HapticLink&) = delete;

  /// Starts the channel thread (setup time). Returns "" or why the real-time priority was refused.
  std::string start();
  /// Sends bye, stops and joins the channel thread. Idempotent.
  void stop() noexcept;

  // --- servo thread -------------------------------------------------------------------
  /// RemoteLink: this tick's local state (no force, no flags).
  void push_local(core::Nanos now, const MotionState& local) noexcept override;
  /// RemoteLink: the books push_local sends from now on.
  void set_local_energy(const PortEnergy& energy) noexcept override { local_energy_ = energy; }
  /// This tick's local state with force and flags. False when the queue is full (counted).
  /// With send_from servo: kept for after_tick() (a second push before it replaces the first,
  /// counted as dropped).
  bool push(const LocalSample& sample) noexcept;
  /// RemoteLink: with send_from servo, sends the pushed sample and the channel's outbox
  /// (non-blocking; a refused send is counted and dropped); nothing otherwise.
  void after_tick() noexcept override;
  /// RemoteLink: the remote state to track at `now` (see the file comment).
  [[nodiscard]] RemoteView remote(core::Nanos now) noexcept override;
  /// The newest published snapshot (frame, state, T_d^max, counters).
  [[nodiscard]] const RemoteSnapshot& latest() noexcept;
  /// Switches the receive-side predictor (any thread; applied by the channel thread).
  void set_method(predictor::Method method) noexcept override;
  [[nodiscard]] predictor::Method method() const noexcept override;

  // --- one monitoring thread -------------------------------------------------------------
  /// Full status, refreshed every status_interval by the channel thread.
  [[nodiscard]] ChannelStatus status() noexcept;
  /// Samples refused by push() because the queue was full.
  [[nodiscard]] std::uint64_t dropped_pushes() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  /// SendThread::servo: channel datagrams its full outbox refused (part of send_failures).
  [[nodiscard]] std::uint64_t outbox_refused() const noexcept;
  /// SendThread::servo: clock-sync and hello datagrams re-stamped at transmit by the outbox.
  [[nodiscard]] std::uint64_t outbox_restamped() const noexcept;
  /// CPU time the channel thread has used so far (pthread CPU clock; 0 before start()).
  /// What its wake-ups and wake-ahead polling cost (tools/bench/link_bench). Any thread.
  [[nodiscard]] core::Nanos cpu_time() const noexcept;
  /// Passes of the channel thread's loop (a liveness figure).
  [[nodiscard]] std::uint64_t loops() const noexcept { return loops_.load(std::memory_order_relaxed); }

 private:
  struct Impl;
  void run() noexcept;

  std::unique_ptr<Impl> impl_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint8_t> method_;
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> loops_{0};
  std::atomic<std::int64_t> wake_ahead_ns_{0};
  PortEnergy local_energy_{};  // servo thread only
  // send_from servo: the servo thread's figures (written by it, read by the monitoring thread).
  std::atomic<std::uint64_t> servo_samples_sent_{0}, servo_datagrams_sent_{0}, servo_send_failures_{0},
      servo_starving_sent_{0};
  std::atomic<std::uint64_t> last_sequence_{0};  // the servo's last sample sequence (for the bye)
  std::thread thread_;
};

/// The servo-facing view of a playout frame at servo time `now`: the frame advanced by a
/// constant-jerk Taylor step of at most `bridge_limit` (the playout-to-servo phase), the
/// link status, freshness and counters. Shared by HapticLink and InlineLink. A frame
/// older than 2·bridge_limit is not fresh (the channel thread is not keeping up).
[[nodiscard]] RemoteView view_of(core::Nanos now, core::LinkState state, bool have_frame, const PlayoutFrame& frame,
                                       core::Nanos mean_delay, const ChannelCounters& counters,
                                       core::Nanos bridge_limit) noexcept;


}  // namespace telementor::link
