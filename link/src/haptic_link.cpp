#include "telementor/link/haptic_link.hpp"
#include "telementor/link/band_limited_predictor.hpp"
#include "telementor/core/thread_priority.hpp"

#include <sys/prctl.h>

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
}  // namespace

struct HapticLink::Impl final : PlayoutSink {
  Impl(core::DatagramTransport& transport, const core::Clock& clock_, const HapticLinkConfig& config_, core::Doorbell* wake,
       StatePredictor* given, PlayoutSink* observer_)
      : clock(clock_),
        config(config_),
        predictor(choose(given, own_predictor, config_.predictor)),
        band(config_.prediction_bandwidth_hz > 0.0
                 ? std::make_unique<BandLimitedPredictor>(*predictor, config_.prediction_bandwidth_hz)
                 : nullptr),
        observer(observer_),
        bell(wake != nullptr ? wake : &own_bell),
        channel(transport, band ? *band : *predictor, config_.channel, this),
        queue(std::max<std::size_t>(config_.queue_capacity, 1)) {}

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
  if (!impl_->queue.push(sample)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  impl_->bell->ring();
  return true;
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
  return v;
}

RemoteView HapticLink::remote(core::Nanos now) noexcept {
  const RemoteSnapshot& s = latest();
  RemoteView v =
      view_of(now, s.state, s.have_frame, s.frame, s.mean_delay, s.counters, impl_->config.channel.sample_period * 2);
  v.remote_energy_in_mj = s.remote_energy_in_mj;
  v.remote_energy_samples = s.remote_energy_samples;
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

ChannelStatus HapticLink::status() noexcept {
  impl_->statuses.update();
  return impl_->statuses.front();
}

}  // namespace telementor::link
