#include "telementor/hrtc/haptic_link.hpp"
#include "telementor/hrtc/thread_priority.hpp"

#include <algorithm>
#include <boost/lockfree/spsc_queue.hpp>

namespace telementor::link {

hrtc::LinkStatus to_link_status(LinkState s) noexcept {
  switch (s) {
    case LinkState::up: return hrtc::LinkStatus::up;
    case LinkState::handshaking: return hrtc::LinkStatus::handshaking;
    case LinkState::down: break;
  }
  return hrtc::LinkStatus::down;
}

namespace {
StatePredictor* choose(StatePredictor* given, std::unique_ptr<RemoteStatePredictor>& own,
                       const predictor::RemotePredictorConfig& config) {
  if (given != nullptr) return given;
  own = std::make_unique<RemoteStatePredictor>(config);
  return own.get();
}
}  // namespace

struct HapticLink::Impl final : PlayoutSink {
  Impl(DatagramTransport& transport, const Clock& clock_, const HapticLinkConfig& config_, Doorbell* wake,
       StatePredictor* given, PlayoutSink* observer_)
      : clock(clock_),
        config(config_),
        predictor(choose(given, own_predictor, config_.predictor)),
        observer(observer_),
        bell(wake != nullptr ? wake : &own_bell),
        channel(transport, *predictor, config_.channel, this),
        queue(std::max<std::size_t>(config_.queue_capacity, 1)) {}

  void on_frame(const PlayoutFrame& f) noexcept override {
    last_frame = f;
    have_frame = true;
    dirty = true;
    if (observer != nullptr) observer->on_frame(f);
  }
  void on_max_delay_changed(Nanos old_value, Nanos new_value, Nanos now) noexcept override {
    dirty = true;
    if (observer != nullptr) observer->on_max_delay_changed(old_value, new_value, now);
  }
  void on_sample_received(const SampleMessage& sample, Nanos rx_time) noexcept override {
    if (observer != nullptr) observer->on_sample_received(sample, rx_time);
  }
  void on_link_down(Nanos now) noexcept override {
    have_frame = false;  // nothing stale reaches the servo once the link is down
    dirty = true;
    if (observer != nullptr) observer->on_link_down(now);
  }

  void publish(Nanos now) noexcept {
    RemoteSnapshot& s = snapshots.back();
    s.state = channel.state();
    s.have_frame = have_frame && s.state == LinkState::up;
    s.frame = last_frame;
    s.max_delay = channel.jitter_buffer().max_delay();
    s.mean_delay = channel.jitter_buffer().delay().mean();
    s.counters = channel.counters();
    s.sequence = ++published;
    snapshots.publish();
    dirty = false;
    next_publish = now + std::chrono::milliseconds(10);
  }

  const Clock& clock;
  HapticLinkConfig config;
  std::unique_ptr<RemoteStatePredictor> own_predictor;
  StatePredictor* predictor;
  PlayoutSink* observer;
  Doorbell own_bell;
  Doorbell* bell;
  HapticChannel channel;
  boost::lockfree::spsc_queue<LocalSample> queue;
  TripleBuffer<RemoteSnapshot> snapshots;
  TripleBuffer<ChannelStatus> statuses;
  PlayoutFrame last_frame;
  bool have_frame = false;
  bool dirty = true;
  std::uint64_t published = 0;
  Nanos next_publish{Nanos::min()};
  Nanos next_status{Nanos::min()};
  predictor::Method applied_method = predictor::Method::adaptive;
};

HapticLink::HapticLink(DatagramTransport& transport, const Clock& clock, const HapticLinkConfig& config,
                       Doorbell* wake, StatePredictor* predictor, PlayoutSink* observer)
    : impl_(std::make_unique<Impl>(transport, clock, config, wake, predictor, observer)),
      method_(static_cast<std::uint8_t>(config.predictor.method)) {
  impl_->applied_method = config.predictor.method;
}

HapticLink::~HapticLink() { stop(); }

std::string HapticLink::start() {
  if (running_.exchange(true)) return {};
  thread_ = std::thread([this] { run(); });
  return set_realtime_priority(thread_, impl_->config.realtime_priority);
}

void HapticLink::stop() noexcept {
  if (!running_.exchange(false)) return;
  impl_->bell->ring();
  if (thread_.joinable()) thread_.join();
}

void HapticLink::run() noexcept {
  Impl& im = *impl_;
  while (running_.load(std::memory_order_acquire)) {
    const std::uint32_t token = im.bell->token();
    loops_.fetch_add(1, std::memory_order_relaxed);
    const auto wanted = static_cast<predictor::Method>(method_.load(std::memory_order_relaxed));
    if (wanted != im.applied_method && im.own_predictor) {
      im.own_predictor->inner().set_method(wanted);
      im.applied_method = wanted;
    }
    LocalSample s;
    while (im.queue.pop(s)) (void)im.channel.send_sample(s.time, s.state, s.force_n, s.flags);

    const Nanos now = im.clock.now();
    const LinkState before = im.channel.state();
    im.channel.poll(now);
    if (im.dirty || im.channel.state() != before || now >= im.next_publish) im.publish(now);
    if (now >= im.next_status) {
      im.statuses.back() = im.channel.status(now);
      im.statuses.publish();
      im.next_status = now + im.config.status_interval;
    }

    if (im.queue.read_available() > 0) continue;  // a push raced in: send it now
    const Nanos next = im.channel.next_event_time();
    const Nanos now2 = im.clock.now();
    // next may be Nanos::min() ("due at once"): compare before subtracting, which would overflow.
    const Nanos wait = next == Nanos::max() ? im.config.max_sleep
                       : next <= now2       ? Nanos{0}
                                            : std::min(next - now2, im.config.max_sleep);
    if (im.config.spin_before_sleep > Nanos{0}) {
      const Nanos spin_until = now2 + std::min(wait, im.config.spin_before_sleep);
      while (im.bell->token() == token && im.clock.now() < spin_until) {
      }
      if (im.bell->token() != token) continue;
    }
    im.bell->wait(token, wait);
  }
  im.channel.send_bye(im.clock.now());
  im.statuses.back() = im.channel.status(im.clock.now());
  im.statuses.publish();
}

void HapticLink::push_local(Nanos now, const MotionState& local) noexcept {
  LocalSample s;
  s.time = now;
  s.state = local;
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

hrtc::RemoteView HapticLink::remote(Nanos now) noexcept {
  const RemoteSnapshot& s = latest();
  hrtc::RemoteView v;
  v.status = to_link_status(s.state);
  const ChannelCounters& c = s.counters;
  v.counters.sent = c.samples_sent;
  v.counters.received = c.samples.played;
  v.counters.lost = c.samples.lost();
  v.counters.late = c.samples.late;
  v.counters.duplicates = c.samples.duplicate;
  v.counters.held = c.samples.concealed;
  if (!s.have_frame) return v;
  // Bridge the phase between the playout tick and this servo tick (≤ 2·T_s).
  const Nanos limit = impl_->config.channel.sample_period * 2;
  const double tau = to_seconds(std::clamp(now - s.frame.due_time, Nanos{0}, limit));
  const MotionState& f = s.frame.state;
  v.state.position_mm = f.position_mm + tau * f.velocity_mm_s + (tau * tau / 2) * f.acceleration_mm_s2 +
                        (tau * tau * tau / 6) * f.jerk_mm_s3;
  v.state.velocity_mm_s = f.velocity_mm_s + tau * f.acceleration_mm_s2 + (tau * tau / 2) * f.jerk_mm_s3;
  v.state.acceleration_mm_s2 = f.acceleration_mm_s2 + tau * f.jerk_mm_s3;
  v.state.jerk_mm_s3 = f.jerk_mm_s3;
  v.fresh = s.state == LinkState::up && s.frame.source == PlayoutFrame::Source::received;
  v.one_way_delay = s.frame.one_way_delay > Nanos{0} ? s.frame.one_way_delay : s.mean_delay;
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
