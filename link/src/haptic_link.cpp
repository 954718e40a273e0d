#include "telementor/link/haptic_link.hpp"
#include "telementor/link/band_limited_predictor.hpp"
#include "telementor/core/thread_priority.hpp"

#include <pthread.h>
#include <sys/prctl.h>
#include <time.h>

#include <algorithm>
#include <boost/lockfree/spsc_queue.hpp>

namespace telementor::link {

namespace {
// How long until `t` (0 if it is past), without overflowing for t = Nanos::min().
core::Nanos time_until(core::Nanos t, core::Nanos now) noexcept { return t <= now ? core::Nanos{0} : t - now; }

StatePredictor* choose(StatePredictor* given, std::unique_ptr<RemoteStatePredictor>& own,
                       const predictor::RemotePredictorConfig& config) {
  if (given != nullptr) return given;
  own = std::make_unique<RemoteStatePredictor>(config);
  return own.get();
}
// The channel thread's datagrams on their way to the one sending thread (the servo's, under
// SendThread::servo): copied into a fixed ring; receive and timing pass through. A datagram
// that carries its own transmit time (a clock-sync request's t1, a reply's t3, a hello's
// send time) is re-stamped as it really leaves: it waited up to a servo period here, and
// that wait, read as network delay, biased the clock offset by up to ±0.46 ms.
class Outbox final : public core::DatagramTransport {
 public:
  Outbox(core::DatagramTransport& wire, std::size_t capacity, const core::Clock& clock, std::uint64_t session_id,
         core::Role role)
      : wire_(wire), clock_(clock), ring_(std::max<std::size_t>(capacity, 1)), decoder_(PeerExpectation{session_id, role}) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    if (payload.size() > core::kMaxDatagramBytes) return core::TransportErrc::too_large;
    Datagram d;
    d.size = static_cast<std::uint16_t>(payload.size());
    std::copy(payload.begin(), payload.end(), d.bytes.begin());
    if (!ring_.push(d)) {  // the channel counts it as a send failure
      refused_.fetch_add(1, std::memory_order_relaxed);
      return core::TransportErrc::would_block;
    }
    return {};
  }
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override {
    return wire_.receive(buffer, info);
  }
  [[nodiscard]] core::Nanos next_event_time() const noexcept override { return wire_.next_event_time(); }
  void wait_readable(core::Nanos timeout) noexcept override { wire_.wait_readable(timeout); }
  // On the sending thread: forwards what waits to the wire; counts what it sent and refused.
  void drain(std::uint64_t& sent, std::uint64_t& failed) noexcept {
    Datagram d;
    while (ring_.pop(d)) {
      std::span<const std::byte> out = std::span(d.bytes).first(d.size);
      const std::size_t n = restamp(out);
      if (n > 0) out = std::span(tx_).first(n);
      if (wire_.send(out)) ++failed;
      else ++sent;
    }
  }
  [[nodiscard]] std::uint64_t refused() const noexcept { return refused_.load(std::memory_order_relaxed); }
  /// Datagrams re-stamped at transmit (sync requests, replies, hellos).
  [[nodiscard]] std::uint64_t restamped() const noexcept { return restamped_.load(std::memory_order_relaxed); }

 private:
  struct Datagram {
    std::uint16_t size = 0;
    std::array<std::byte, core::kMaxDatagramBytes> bytes;
  };
  // The datagram with its transmit time set to now, encoded into tx_ (its size), or 0 to
  // send it as it is (no time of its own, or not ours to read). Never earlier than stamped.
  std::size_t restamp(std::span<const std::byte> datagram) noexcept {
    if (decoder_.decode(datagram, message_) != RejectReason::accepted) return 0;
    const core::Nanos now = clock_.now();
    switch (message_.kind) {
      case MessageKind::sync_request:
        message_.sync_request.t1_origin = std::max(now, message_.sync_request.t1_origin);
        break;
      case MessageKind::sync_reply:
        message_.sync_reply.t3_transmit = std::max(now, message_.sync_reply.t3_transmit);
        break;
      case MessageKind::hello:
        message_.hello.send_time = std::max(now, message_.hello.send_time);
        break;
      default:
        return 0;
    }
    const std::size_t n = encoder_.encode(message_, tx_);
    if (n > 0) restamped_.fetch_add(1, std::memory_order_relaxed);
    return n;
  }

  core::DatagramTransport& wire_;
  const core::Clock& clock_;
  boost::lockfree::spsc_queue<Datagram> ring_;
  std::atomic<std::uint64_t> refused_{0}, restamped_{0};
  // Sending thread only: our own datagrams read back (as the peer would, but from us).
  Decoder decoder_;
  Encoder encoder_;
  Message message_;
  std::array<std::byte, core::kMaxDatagramBytes> tx_{};
};

// The channel's config as the link runs it: under SendThread::servo the outbox re-stamps a
// sync request's t1 as it leaves, so its reply echoes a later t1 than the channel kept.
HapticChannelConfig channel_config(const HapticLinkConfig& c) {
  HapticChannelConfig ch = c.channel;
  if (c.send_from == SendThread::servo) {
    ch.clock_sync.transmit_restamp_tolerance = std::max(ch.clock_sync.transmit_restamp_tolerance, kOutboxRestampTolerance);
  }
  return ch;
}

}  // namespace

struct HapticLink::Impl final : PlayoutSink {
  Impl(core::DatagramTransport& transport, const core::Clock& clock_, const HapticLinkConfig& config_, core::Doorbell* wake,
       StatePredictor* given, PlayoutSink* observer_)
      : clock(clock_),
        config(config_),
        predictor(choose(given, own_predictor,
                         scored_through_band(config_.predictor, config_.prediction_bandwidth_hz,
                                             config_.prediction_bandwidth_cycles))),
        band(config_.prediction_bandwidth_hz > 0.0
                 ? std::make_unique<BandLimitedPredictor>(*predictor, config_.prediction_bandwidth_hz,
                                                         config_.prediction_bandwidth_cycles)
                 : nullptr),
        observer(observer_),
        bell(wake != nullptr ? wake : &own_bell),
        wire(transport),
        outbox(transport, config_.outbox_capacity, clock_, config_.channel.session_id, config_.channel.role),
        channel(config_.send_from == SendThread::servo ? static_cast<core::DatagramTransport&>(outbox) : transport,
                band ? *band : *predictor, channel_config(config_), this),
        queue(std::max<std::size_t>(config_.queue_capacity, 1)) {
    // The servo's own sample datagrams: the channel's session, sender and version.
    sample_message.session_id = config.channel.session_id;
    sample_message.sender = config.channel.role;
    sample_message.version = kProtocolVersion;
    sample_message.kind = MessageKind::sample;
  }

  void on_frame(const PlayoutFrame& f) noexcept override {
    last_frame = f;
    have_frame = true;
    dirty = true;
    if (observer != nullptr) observer->on_frame(f);
  }
  void on_max_delay_changed(core::Nanos old_value, core::Nanos new_value, core::Nanos now) noexcept override {
    dirty = true;
    if (observer != nullptr) observer->on_max_delay_changed(old_value, new_value, now);
  }
  void on_sample_received(const SampleMessage& sample, core::Nanos rx_time) noexcept override {
    if (observer != nullptr) observer->on_sample_received(sample, rx_time);
  }
  void on_link_down(core::Nanos now) noexcept override {
    have_frame = false;  // nothing stale reaches the servo once the link is down
    dirty = true;
    if (observer != nullptr) observer->on_link_down(now);
  }

  void publish(core::Nanos now) noexcept {
    RemoteSnapshot& s = snapshots.back();
    s.state = channel.state();
    s.have_frame = have_frame && s.state == core::LinkState::up;
    s.frame = last_frame;
    s.max_delay = channel.jitter_buffer().max_delay();
    s.mean_delay = channel.jitter_buffer().delay().mean();
    s.counters = channel.counters();
    s.remote_energy_in_mj = channel.remote_energy().received_mj();
    s.remote_energy_samples = channel.remote_energy().samples();
    s.peer_starving = channel.peer_starving();
    s.peer_starved_permille = channel.peer_starved_permille();
    s.starving = channel.starving();
    s.starved_permille = channel.starved_permille();
    s.sequence = ++published;
    snapshots.publish();
    dirty = false;
    next_publish = now + std::chrono::milliseconds(10);
  }

  const core::Clock& clock;
  HapticLinkConfig config;
  std::unique_ptr<RemoteStatePredictor> own_predictor;
  StatePredictor* predictor;
  std::unique_ptr<BandLimitedPredictor> band;  // the loop's band limit around `predictor`
  PlayoutSink* observer;
  core::Doorbell own_bell;
  core::Doorbell* bell;
  core::DatagramTransport& wire;  // the transport below the channel (and the outbox)
  Outbox outbox;                  // used under SendThread::servo only
  HapticChannel channel;
  boost::lockfree::spsc_queue<LocalSample> queue;
  core::TripleBuffer<RemoteSnapshot> snapshots;
  core::TripleBuffer<ChannelStatus> statuses;
  PlayoutFrame last_frame;
  bool have_frame = false;
  bool dirty = true;
  std::uint64_t published = 0;
  core::Nanos next_publish{core::Nanos::min()};
  core::Nanos next_status{core::Nanos::min()};
  predictor::Method applied_method = predictor::Method::adaptive;
  // SendThread::servo, servo thread only: the sample of this tick and how it is sent.
  LocalSample pending;
  bool have_pending = false;
  std::uint64_t next_sequence = 1;
  std::uint64_t sent = 0, datagrams = 0, failures = 0, starving_sent = 0;
  Encoder encoder;
  Message sample_message;
  std::array<std::byte, core::kMaxDatagramBytes> tx{};
};

HapticLink::HapticLink(core::DatagramTransport& transport, const core::Clock& clock, const HapticLinkConfig& config,
                       core::Doorbell* wake, StatePredictor* predictor, PlayoutSink* observer)
    : impl_(std::make_unique<Impl>(transport, clock, config, wake, predictor, observer)),
      method_(static_cast<std::uint8_t>(config.predictor.method)) {
  impl_->applied_method = config.predictor.method;
}

HapticLink::~HapticLink() { stop(); }

std::string HapticLink::start() {
  if (running_.exchange(true)) return {};
  thread_ = std::thread([this] { run(); });
  std::string note = core::set_realtime_priority(thread_, impl_->config.realtime_priority);
  if (note.empty() && impl_->config.realtime_priority > 0) {
    wake_ahead_ns_.store(impl_->config.wake_ahead.count(), std::memory_order_relaxed);
  }
  return note;
}

void HapticLink::stop() noexcept {
  if (!running_.exchange(false)) return;
  impl_->bell->ring();
  if (thread_.joinable()) thread_.join();
  // The bye (and whatever else waits) leaves from here: the servo no longer pushes.
  if (impl_->config.send_from == SendThread::servo) after_tick();
}

void HapticLink::run() noexcept {
  Impl& im = *impl_;
  // Sleeps of a normal-priority thread end up to 50 µs late by default (timer slack): that
  // lateness would show in every playout slot. SCHED_FIFO threads have none anyway.
  (void)::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  // Named, so per-thread CPU (top -H, /proc/PID/task) says where a flood's time goes.
  (void)::prctl(PR_SET_NAME, "tm-link", 0UL, 0UL, 0UL);
  const core::Nanos period = im.config.channel.sample_period;
  core::Nanos last_push{core::Nanos::min()};  // when this thread last found a push waiting
  while (running_.load(std::memory_order_acquire)) {
    const std::uint32_t token = im.bell->token();
    loops_.fetch_add(1, std::memory_order_relaxed);
    const auto wanted = static_cast<predictor::Method>(method_.load(std::memory_order_relaxed));
    if (wanted != im.applied_method && im.own_predictor) {
      im.own_predictor->inner().set_method(wanted);
      im.applied_method = wanted;
    }
    LocalSample s;
    bool pushed = false;
    while (im.queue.pop(s)) {
      (void)im.channel.send_sample(s.time, s.state, s.force_n, s.flags, s.energy);
      pushed = true;
    }

    const core::Nanos now = im.clock.now();
    if (pushed) last_push = now;
    const core::LinkState before = im.channel.state();
    im.channel.poll(now);
    if (im.dirty || im.channel.state() != before || now >= im.next_publish) im.publish(now);
    if (now >= im.next_status) {
      im.statuses.back() = im.channel.status(now);
      im.statuses.publish();
      im.next_status = now + im.config.status_interval;
    }

    if (im.queue.read_available() > 0) continue;  // a push raced in: send it now
    const core::Nanos next = im.channel.next_event_time();
    const core::Nanos now2 = im.clock.now();
    const core::Nanos ahead{wake_ahead_ns_.load(std::memory_order_relaxed)};
    if (ahead <= core::Nanos{0}) {
      // next may be Nanos::min() ("due at once"): time_until compares before subtracting.
      const core::Nanos wait = next == core::Nanos::max() ? im.config.max_sleep : std::min(time_until(next, now2), im.config.max_sleep);
      im.bell->wait(token, wait);
      continue;
    }
    // Wake-ahead: sleep until `ahead` before the next expected event, then poll for it. A
    // push is expected one period after the last while the servo keeps pushing (a stopped
    // servo costs nothing); it is given up `ahead` after its expected time.
    core::Nanos expected_push = core::Nanos::max();
    if (last_push != core::Nanos::min() && now2 - last_push < 4 * period) {
      expected_push = last_push + period;
      while (expected_push + ahead < now2) expected_push += period;
    }
    const core::Nanos event = std::min(next, expected_push);
    const core::Nanos wait =
        event == core::Nanos::max() ? im.config.max_sleep : std::min(time_until(event, now2 + ahead), im.config.max_sleep);
    if (wait > core::Nanos{0}) {
      im.bell->wait(token, wait);
      if (im.bell->pending(token)) continue;
      if (time_until(event, im.clock.now()) > ahead) continue;  // max_sleep cut the sleep short
    }
    const core::Nanos give_up = std::min(next, expected_push == core::Nanos::max() ? core::Nanos::max() : expected_push + ahead);
    while (!im.bell->pending(token) && im.queue.read_available() == 0 && im.clock.now() < give_up &&
           running_.load(std::memory_order_relaxed)) {
    }
  }
  if (im.config.send_from == SendThread::servo) im.channel.set_last_sequence_sent(last_sequence_.load(std::memory_order_acquire));
  im.channel.send_bye(im.clock.now());
  im.statuses.back() = im.channel.status(im.clock.now());
  im.statuses.publish();
}

void HapticLink::push_local(core::Nanos now, const MotionState& local) noexcept {
  LocalSample s;
  s.time = now;
  s.state = local;
  s.energy = local_energy_;
  (void)push(s);
}

bool HapticLink::push(const LocalSample& sample) noexcept {
  Impl& im = *impl_;
  if (im.config.send_from == SendThread::servo) {
    if (im.have_pending) dropped_.fetch_add(1, std::memory_order_relaxed);  // two pushes in one tick
    im.pending = sample;
    im.have_pending = true;
    return true;
  }
  if (!impl_->queue.push(sample)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  impl_->bell->ring();
  return true;
}

core::Nanos HapticLink::cpu_time() const noexcept {
  if (!running_.load(std::memory_order_acquire)) return core::Nanos{0};
  clockid_t id{};
  timespec ts{};
  // const_cast: std::thread::native_handle() is non-const, the handle is only read.
  if (pthread_getcpuclockid(const_cast<std::thread&>(thread_).native_handle(), &id) != 0 || clock_gettime(id, &ts) != 0)
    return core::Nanos{0};
  return core::Nanos{static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec};
}

void HapticLink::after_tick() noexcept {
  Impl& im = *impl_;
  if (im.config.send_from != SendThread::servo) return;
  if (im.have_pending) {
    im.have_pending = false;
    const LocalSample& p = im.pending;
    SampleMessage& m = im.sample_message.sample;
    m.sequence = im.next_sequence++;
    m.send_time = p.time;
    m.state = p.state;
    m.force_n = p.force_n;
    m.flags = p.flags;
    m.energy = p.energy;
    // What our playout is doing, as the channel thread last published it (this tick's
    // remote() took the newest snapshot).
    const RemoteSnapshot& own = im.snapshots.front();
    m.starved_permille = own.starved_permille;
    if (own.starving) m.flags |= sample_flags::kPlayoutStarving;
    const std::size_t n = im.encoder.encode(im.sample_message, im.tx);
    if (n == 0 || im.wire.send(std::span(im.tx).first(n))) {
      ++im.failures;
    } else {
      ++im.sent;
      ++im.datagrams;
      if (own.starving) ++im.starving_sent;
    }
    last_sequence_.store(m.sequence, std::memory_order_release);
  }
  im.outbox.drain(im.datagrams, im.failures);
  servo_samples_sent_.store(im.sent, std::memory_order_relaxed);
  servo_datagrams_sent_.store(im.datagrams, std::memory_order_relaxed);
  servo_send_failures_.store(im.failures, std::memory_order_relaxed);
  servo_starving_sent_.store(im.starving_sent, std::memory_order_relaxed);
}

const RemoteSnapshot& HapticLink::latest() noexcept {
  impl_->snapshots.update();
  return impl_->snapshots.front();
}

RemoteView view_of(core::Nanos now, core::LinkState state, bool have_frame, const PlayoutFrame& frame, core::Nanos mean_delay,
                         const ChannelCounters& c, core::Nanos bridge_limit) noexcept {
  RemoteView v;
  v.status = state;
  v.counters.sent = c.samples_sent;
  v.counters.received = c.samples.played;
  v.counters.lost = c.samples.lost();
  v.counters.late = c.samples.late;
  v.counters.duplicates = c.samples.duplicate;
  v.counters.held = c.samples.concealed;
  if (!have_frame || state != core::LinkState::up) return v;
  // Bridge the phase between the playout tick and this servo tick.
  const double tau = core::to_seconds(std::clamp(now - frame.due_time, core::Nanos{0}, bridge_limit));
  const MotionState& f = frame.state;
  v.state.position_mm = f.position_mm + tau * f.velocity_mm_s + (tau * tau / 2) * f.acceleration_mm_s2 +
                        (tau * tau * tau / 6) * f.jerk_mm_s3;
  v.state.velocity_mm_s = f.velocity_mm_s + tau * f.acceleration_mm_s2 + (tau * tau / 2) * f.jerk_mm_s3;
  v.state.acceleration_mm_s2 = f.acceleration_mm_s2 + tau * f.jerk_mm_s3;
  v.state.jerk_mm_s3 = f.jerk_mm_s3;
  // A frame older than a few T_s means the channel thread is not keeping up (starved, or
  // stalled): not something to pull a hand towards.
  v.fresh = frame.source == PlayoutFrame::Source::received && now - frame.due_time <= bridge_limit * 2;
  v.one_way_delay = frame.one_way_delay > core::Nanos{0} ? frame.one_way_delay : mean_delay;
  v.playout_delay = frame.max_delay;
  v.has_received = true;
  v.received = frame.received_state;
  v.received_sent_at = frame.received_sent_local;
  return v;
}

RemoteView HapticLink::remote(core::Nanos now) noexcept {
  const RemoteSnapshot& s = latest();
  RemoteView v =
      view_of(now, s.state, s.have_frame, s.frame, s.mean_delay, s.counters, impl_->config.channel.sample_period * 2);
  v.remote_energy_in_mj = s.remote_energy_in_mj;
  v.remote_energy_samples = s.remote_energy_samples;
  v.counters.sent += impl_->sent;  // SendThread::servo: this thread's own (0 otherwise)
  v.peer_starving = s.peer_starving && v.status == core::LinkState::up;
  v.peer_starved_permille = s.peer_starved_permille;
  return v;
}

void HapticLink::set_method(predictor::Method method) noexcept {
  method_.store(static_cast<std::uint8_t>(method), std::memory_order_relaxed);
  impl_->bell->ring();
}

predictor::Method HapticLink::method() const noexcept {
  return static_cast<predictor::Method>(method_.load(std::memory_order_relaxed));
}

std::uint64_t HapticLink::outbox_refused() const noexcept { return impl_->outbox.refused(); }
std::uint64_t HapticLink::outbox_restamped() const noexcept { return impl_->outbox.restamped(); }

ChannelStatus HapticLink::status() noexcept {
  impl_->statuses.update();
  ChannelStatus s = impl_->statuses.front();
  // SendThread::servo: the samples went out from the servo thread and the channel's datagrams
  // through it (the channel counted the outbox as sent; a full outbox as a failure).
  s.counters.samples_sent += servo_samples_sent_.load(std::memory_order_relaxed);
  s.counters.send_failures += servo_send_failures_.load(std::memory_order_relaxed);
  s.counters.starving_samples_sent += servo_starving_sent_.load(std::memory_order_relaxed);
  if (impl_->config.send_from == SendThread::servo) s.counters.datagrams_sent = servo_datagrams_sent_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace telementor::link
