#include "telementor/error.hpp"
#include "telementor/link/haptic_channel.hpp"

#include <algorithm>
#include <stdexcept>

namespace telementor::link {

void HapticChannelConfig::validate() const {
  if (role == core::Role::unspecified) throw InvalidArgument("channel.role must be mentor or trainee");
  if (sample_period <= core::Nanos{0}) throw InvalidArgument("channel.sample_period must be > 0");
  if (hello_interval <= core::Nanos{0}) throw InvalidArgument("channel.hello_interval must be > 0");
  if (status_interval <= core::Nanos{0}) throw InvalidArgument("channel.status_interval must be > 0");
  if (local_stall_threshold < core::Nanos{0}) throw InvalidArgument("channel.local_stall_threshold must be >= 0");
  if (!(starving_share > 0.0 && starving_share <= 1.0)) throw InvalidArgument("channel.starving_share must be in (0, 1]");
  if (starving_late_slack < core::Nanos{0}) throw InvalidArgument("channel.starving_late_slack must be >= 0");
  JitterBufferConfig j = jitter;
  j.sample_period = sample_period;
  j.validate();
  clock_sync.validate();
  limits.validate();
}

HapticChannelConfig HapticChannel::normalized(HapticChannelConfig c) {
  c.jitter.sample_period = c.sample_period;
  c.validate();
  return c;
}

HapticChannel::HapticChannel(core::DatagramTransport& transport, StatePredictor& predictor,
                             const HapticChannelConfig& config, PlayoutSink* sink)
    : config_(normalized(config)),
      transport_(transport),
      decoder_(PeerExpectation{config_.session_id, core::peer_of(config_.role)}, config_.limits),
      sync_(config_.clock_sync),
      jitter_(config_.jitter, predictor),
      user_sink_(sink) {
  adapter_.self = this;
  message_.session_id = config_.session_id;
  message_.sender = config_.role;
  message_.version = kProtocolVersion;
}

bool HapticChannel::send_message(MessageKind kind) noexcept {
  message_.kind = kind;
  const std::size_t n = encoder_.encode(message_, tx_buffer_);
  if (n == 0 || transport_.send(std::span(tx_buffer_).first(n))) {
    ++counters_.send_failures;
    return false;
  }
  ++counters_.datagrams_sent;
  return true;
}

std::error_code HapticChannel::send_sample(core::Nanos now, const MotionState& state, const Vec3& force_n,
                                           std::uint32_t flags, const PortEnergy& energy) noexcept {
  SampleMessage& s = message_.sample;
  s.sequence = next_sequence_++;
  s.send_time = now;
  s.state = state;
  s.force_n = force_n;
  s.flags = flags;
  s.energy = energy;
  s.starved_permille = starved_permille();
  const bool starving_now = starving();
  if (starving_now) s.flags |= sample_flags::kPlayoutStarving;
  message_.kind = MessageKind::sample;
  const std::size_t n = encoder_.encode(message_, tx_buffer_);
  if (n == 0) {
    ++counters_.send_failures;
    return make_error_code(core::TransportErrc::too_large);
  }
  const std::error_code ec = transport_.send(std::span(tx_buffer_).first(n));
  if (ec) {
    ++counters_.send_failures;
    return ec;
  }
  ++counters_.datagrams_sent;
  ++counters_.samples_sent;
  if (starving_now) ++counters_.starving_samples_sent;
  return {};
}

void HapticChannel::send_bye(core::Nanos now) noexcept {
  (void)now;
  message_.bye = {next_sequence_ - 1, 0};
  // A few copies: on a lossy link one bye alone would often leave the peer waiting for
  // its Case II timeout, and without the exact trailing-loss count. The peer's handling is idempotent.
  for (int i = 0; i < 3; ++i) {
    if (send_message(MessageKind::bye)) bye_sent_ = true;
  }
}

void HapticChannel::set_state(core::LinkState s, core::Nanos now) noexcept {
  if (s == state_) return;
  if (state_ == core::LinkState::down) counters_.time_down += now - state_since_;
  state_ = s;
  state_since_ = now;
  ++counters_.state_changes;
}

void HapticChannel::maybe_come_up(core::Nanos now) noexcept {
  if (state_ == core::LinkState::up || !peer_hello_seen_ || !sync_.valid() || sync_samples_ < config_.min_sync_samples) {
    return;
  }
  jitter_.set_clock_offset(sync_.offset());
  jitter_.set_clock_offset_valid(true);
  jitter_.start(now);
  starvation_.clear();
  last_frame_ = now;
  fed_since_up_ = false;
  rejoined_ = was_up_;
  peer_flags_sequence_ = 0;  // the peer's numbering may have started again
  set_state(core::LinkState::up, now);
  was_up_ = true;
}

void HapticChannel::update_starving(core::Nanos now) noexcept {
  // Up with no frame: the first comes T_d^max after the first sample, then one per T_s. Up
  // again after a down, nothing is fed until the first frame: the down's starvation goes on.
  const bool nothing = state_ != core::LinkState::up || (!fed_since_up_ && rejoined_) ||
                       now - last_frame_ > jitter_.max_delay() + config_.sample_period * PlayoutStarvation::kFrames;
  if (nothing) {
    starving_ = was_up_;
    starved_permille_ = was_up_ ? 1000U : 0U;
    return;
  }
  starving_ = starvation_.share() >= config_.starving_share;
  starved_permille_ = static_cast<std::uint32_t>(starvation_.starved() * 1000 / PlayoutStarvation::kFrames);
}

void HapticChannel::note_peer_sample(const SampleMessage& s) noexcept {
  const bool flagged = (s.flags & sample_flags::kPlayoutStarving) != 0;
  if (flagged) ++counters_.peer_starving_samples;
  // The newest sample's word counts, not a straggler's from before it.
  if (state_ != core::LinkState::up || s.sequence <= peer_flags_sequence_) return;
  peer_flags_sequence_ = s.sequence;
  peer_starving_ = flagged;
  peer_starved_permille_ = s.starved_permille;
}

void HapticChannel::handle(const Message& m, const core::DatagramInfo& info, core::Nanos now) noexcept {
  switch (m.kind) {
    case MessageKind::sample:
      (void)jitter_.on_sample(m.sample, info.rx_time);
      note_peer_sample(m.sample);
      remote_energy_.on_sample(m.sample.energy);  // late or duplicate, its books still count
      if (user_sink_ != nullptr) user_sink_->on_sample_received(m.sample, info.rx_time);
      break;
    case MessageKind::sync_request:
      if (info.rx_time < stall_guard_until_) {
        ++counters_.sync_unanswered_after_stall;
        break;
      }
      // t2: when the request reached our socket; t3: now, but never before t2 (the datagram
      // may have landed after this poll() took its `now`).
      message_.sync_reply = ClockSync::make_reply(m.sync_request, info.rx_time, std::max(now, info.rx_time));
      if (send_message(MessageKind::sync_reply)) ++counters_.sync_replies_sent;
      break;
    case MessageKind::sync_reply:
      if (sync_.on_reply(m.sync_reply, info.rx_time)) ++sync_samples_;
      if (sync_.valid()) {
        jitter_.set_clock_offset(sync_.offset());
        jitter_.set_clock_offset_valid(true);
      }
      maybe_come_up(now);
      break;
    case MessageKind::hello:
      ++counters_.hellos_received;
      if (!m.hello.ack) {
        message_.hello = {true, config_.sample_period, now};
        if (send_message(MessageKind::hello)) ++counters_.hellos_sent;
      }
      peer_hello_seen_ = true;
      if (state_ == core::LinkState::down) set_state(core::LinkState::handshaking, now);
      maybe_come_up(now);
      break;
    case MessageKind::bye:
      ++counters_.byes_received;
      jitter_.note_last_sent(m.bye.last_sequence);
      if (state_ != core::LinkState::down) {
        jitter_.stop();
        go_down(now);
      }
      break;
    case MessageKind::status:
      ++counters_.status_received;
      peer_report_ = m.status;
      have_peer_report_ = true;
      break;
    case MessageKind::none:
      break;
  }
}

void HapticChannel::run_timers(core::Nanos now) noexcept {
  if (state_ != core::LinkState::up && now >= next_hello_) {
    message_.hello = {false, config_.sample_period, now};
    if (send_message(MessageKind::hello)) ++counters_.hellos_sent;
    next_hello_ = now + config_.hello_interval;
  }
  if (auto request = sync_.poll(now)) {
    message_.sync_request = *request;
    if (send_message(MessageKind::sync_request)) ++counters_.sync_requests_sent;
  }
  if (now >= next_status_) {
    const ChannelStatus s = status(now);
    const ChannelCounters& c = s.counters;
    StatusMessage& st = message_.status;
    st.sent = c.samples_sent;
    st.received = c.samples.received;
    st.lost = c.samples.lost();
    st.late = c.samples.late;
    st.duplicate = c.samples.duplicate;
    st.reordered = c.samples.reordered;
    st.malformed = c.malformed;
    st.rejected = c.rejected;
    st.delay_p50 = s.one_way_delay.p50;
    st.delay_p99 = s.one_way_delay.p99;
    st.jitter = s.jitter;
    st.max_delay_budget = s.max_delay;
    st.clock_offset = s.clock_offset;
    st.rtt = s.rtt;
    st.link_state = static_cast<std::uint32_t>(state_);
    (void)send_message(MessageKind::status);
    next_status_ = now + config_.status_interval;
  }
}

core::Nanos HapticChannel::stall_threshold() const noexcept {
  if (config_.local_stall_threshold > core::Nanos{0}) return config_.local_stall_threshold;
  return config_.sample_period * std::max(config_.jitter.max_missing_steps, 1);
}

void HapticChannel::go_down(core::Nanos now) noexcept {
  sync_.reset();
  sync_samples_ = 0;
  peer_hello_seen_ = false;
  next_hello_ = now;
  peer_starving_ = false;  // nothing of the peer is tracked while down: the word is void
  peer_starved_permille_ = 0;
  set_state(core::LinkState::down, now);
  if (user_sink_ != nullptr) user_sink_->on_link_down(now);
}

void HapticChannel::poll(core::Nanos now) noexcept {
  // Our own gap first, before the backlog it left in the socket is read and stamped now.
  if (poll_due_ != core::Nanos::max() && now - poll_due_ > stall_threshold()) {
    ++counters_.local_stalls;
    counters_.longest_stall = std::max(counters_.longest_stall, now - poll_due_);
    jitter_.on_local_stall(now);
    stall_guard_until_ = now + JitterBuffer::kStallDelayGuard;
    if (state_ != core::LinkState::down) go_down(now);
  }
  // Bounded so a flood cannot starve playout; the rest waits for the next poll.
  for (int i = 0; i < 4096; ++i) {
    core::DatagramInfo info;
    if (transport_.receive(rx_buffer_, info)) break;
    ++counters_.datagrams_received;
    if (decoder_.decode(std::span(rx_buffer_).first(info.size), incoming_, info.truncated) !=
        RejectReason::accepted) {
      continue;
    }
    handle(incoming_, info, now);
  }
  run_timers(now);
  jitter_.advance(now, adapter_);
  update_starving(now);
  poll_due_ = std::max(next_event_time(), now);
}

core::Nanos HapticChannel::next_event_time() const noexcept {
  core::Nanos t = std::min({jitter_.next_due(), sync_.next_request_time(), next_status_, transport_.next_event_time()});
  if (state_ != core::LinkState::up) t = std::min(t, next_hello_);
  return t;
}

const ChannelCounters& HapticChannel::counters() const noexcept {
  const RejectCounters& r = decoder_.counters();
  counters_.reject_reasons = r;
  counters_.malformed = r.malformed();
  counters_.rejected = r.rejected();
  counters_.samples = jitter_.counters();
  counters_.sync_samples = sync_.samples();
  counters_.sync_rejected = sync_.rejected();
  return counters_;
}

ChannelStatus HapticChannel::status(core::Nanos now) const noexcept {
  ChannelStatus s;
  s.state = state_;
  s.max_delay = jitter_.max_delay();
  s.clock_offset = sync_.offset();
  s.clock_offset_valid = sync_.valid();
  s.rtt = sync_.rtt();
  s.one_way_delay = jitter_.delay().summary();
  s.jitter = jitter_.jitter().value();
  s.playout_error = jitter_.playout_error().summary();
  s.counters = counters();
  if (state_ == core::LinkState::down) s.counters.time_down += now - state_since_;
  s.peer_report = peer_report_;
  s.have_peer_report = have_peer_report_;
  s.starving = starving();
  s.starved_permille = starved_permille();
  s.peer_starving = peer_starving_;
  s.peer_starved_permille = peer_starved_permille_;
  return s;
}

void HapticChannel::SinkAdapter::on_frame(const PlayoutFrame& f) noexcept {
  const core::Nanos slack = self->config_.starving_late_slack > core::Nanos{0} ? self->config_.starving_late_slack
                                                                                : 2 * self->config_.sample_period;
  self->starvation_.add(f.source == PlayoutFrame::Source::concealed || f.release_time - f.due_time > slack);
  self->last_frame_ = f.release_time;
  self->fed_since_up_ = true;
  if (self->user_sink_ != nullptr) self->user_sink_->on_frame(f);
}

void HapticChannel::SinkAdapter::on_max_delay_changed(core::Nanos old_value, core::Nanos new_value, core::Nanos now) noexcept {
  if (self->user_sink_ != nullptr) self->user_sink_->on_max_delay_changed(old_value, new_value, now);
}

void HapticChannel::SinkAdapter::on_link_down(core::Nanos now) noexcept {
  // The jitter buffer has already cleared itself; a fresh handshake is needed to come back.
  self->go_down(now);
}

}  // namespace telementor::link
