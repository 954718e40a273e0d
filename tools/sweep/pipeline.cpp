#include "telementor/sweep/pipeline.hpp"

#include <utility>  // before Asio (GCC 12 + Boost 1.74, see the toolchain notes)

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>
#include <thread>

#include "telementor/core/memory_transport.hpp"
#include "telementor/hrtc/site.hpp"
#include "telementor/link/haptic_channel.hpp"
#include "telementor/link/link_codec.hpp"
#include "telementor/link/stack.hpp"
#include "telementor/link/state_predictor.hpp"
#include "telementor/predictor/sensor.hpp"

namespace telementor::sweep {

namespace tp = telementor::predictor;

namespace {

constexpr std::uint32_t kSession = 0x5eeb;  // the channel's and the authenticator's

// Every method's predictor behind the one jitter buffer: all observe the same played samples
// and are asked for the same instants (the buffer's timing never depends on the predictor),
// so this is exactly N links with identical datagrams, at the cost of one. Each is the
// HRTC's own link::RemoteStatePredictor; predict() keeps every method's answer for the sink.
class FanOutPredictor final : public link::StatePredictor {
 public:
  FanOutPredictor(const tp::RemotePredictorConfig& base, const std::vector<MethodSpec>& methods)
      : latest_(methods.size()) {
    for (const MethodSpec& m : methods) {
      tp::RemotePredictorConfig c = base;
      c.method = m.method;
      predictors_.push_back(std::make_unique<link::RemoteStatePredictor>(c));
    }
  }
  void reset() noexcept override {
    for (auto& p : predictors_) p->reset();
  }
  void observe(double t_s, const tp::MotionState& s) noexcept override {
    for (auto& p : predictors_) p->observe(t_s, s);
  }
  [[nodiscard]] tp::MotionState predict(double t_s) const noexcept override {
    for (std::size_t m = 0; m < predictors_.size(); ++m) latest_[m] = predictors_[m]->predict(t_s);
    return latest_.front();
  }
  /// Each method's answer to the last predict() call.
  [[nodiscard]] const std::vector<tp::MotionState>& latest() const noexcept { return latest_; }

 private:
  std::vector<std::unique_ptr<link::RemoteStatePredictor>> predictors_;
  mutable std::vector<tp::MotionState> latest_;  // sized at setup; written, never resized
};

core::Nanos period_of(const SweepConfig& c) { return core::from_seconds(1.0 / c.sample_rate_hz); }

core::Nanos max_delay_of(const SweepConfig& c, double delay_ms) {
  return core::from_seconds((delay_ms + c.jitter_ms + c.margin_ms) * 1e-3);
}

// Time for the handshake before the trajectory starts, so the scored part is all played.
core::Nanos handshake_time(const SweepConfig& c, double delay_ms) {
  return std::chrono::milliseconds(300) + 3 * max_delay_of(c, delay_ms);
}

// The sender's measurement and estimation: sensor noise on the true position, then the
// HRTC's own default estimator (hrtc::make_estimator "imm", resolution Δ = the noise half-width).
class SenderEstimator {
 public:
  SenderEstimator(const SweepConfig& c, std::uint64_t seed) : noise_(c.noise_mm, seed * 0x9e3779b97f4a7c15ULL + 17) {
    hrtc::HrtcConfig hc;
    hc.servo.estimator = "imm";
    hc.device.sensor = "grid";  // only its step is read: Δ = step / 2
    hc.device.grid_step_mm = 2.0 * std::max(c.noise_mm, 1e-3);
    const hrtc::GridSensor sensor(Vec3::Constant(hc.device.grid_step_mm));
    estimator_ = hrtc::make_estimator(hc, sensor);
  }
  tp::MotionState sample(const Vec3& true_mm, double dt_s) noexcept {
    return estimator_->update(true_mm + noise_.vector(), dt_s);
  }

 private:
  tp::UniformNoise noise_;
  std::unique_ptr<hrtc::MotionEstimator> estimator_;
};

link::HapticChannelConfig channel_config(const SweepConfig& c, double delay_ms, core::Role role) {
  link::HapticChannelConfig cc;
  cc.role = role;
  cc.session_id = kSession;
  cc.sample_period = period_of(c);
  cc.jitter.mode = link::DelayBudgetMode::preset;
  cc.jitter.preset_max_delay = max_delay_of(c, delay_ms);
  // A preset budget never grows, so the playout ring only needs to cover it (+ M·T_s):
  // a smaller ring makes the 50 links of a default sweep cheaper to set up.
  cc.jitter.max_max_delay = cc.jitter.preset_max_delay + std::chrono::milliseconds(10);
  cc.jitter.capacity = static_cast<std::size_t>((cc.jitter.max_max_delay + cc.sample_period * (cc.jitter.max_missing_steps + 2)) /
                                                cc.sample_period) + 16;
  return cc;
}

// The receive side: the trainee's channel predictors, recording each method's playout.
class Receiver final : public link::PlayoutSink {
 public:
  Receiver(const PipelineSetup& s, core::Nanos epoch)
      : traj_(*s.trajectory), epoch_(epoch), rate_hz_(s.config->sample_rate_hz), fan_(s.config->predictor, s.methods) {
    const std::size_t n = traj_.position_mm.size();
    truth_mm_.assign(n, Vec3::Zero());
    have_.assign(n, 0);
    predicted_mm_.assign(s.methods.size(), std::vector<Vec3>(n, Vec3::Zero()));
  }
  [[nodiscard]] link::StatePredictor& predictor() noexcept { return fan_; }

  void on_frame(const link::PlayoutFrame& f) noexcept override {
    // The frame is the remote state for sender instant send_time + T_d^max.
    const double t = core::to_seconds(f.send_time + f.max_delay - epoch_);
    const double k = std::round(t * rate_hz_);
    if (k < 0.0 || k >= static_cast<double>(have_.size())) return;
    const auto i = static_cast<std::size_t>(k);
    for (std::size_t m = 0; m < predicted_mm_.size(); ++m) predicted_mm_[m][i] = fan_.latest()[m].position_mm;
    truth_mm_[i] = traj_.at(t);
    have_[i] = 1;
  }

  std::vector<ReceiverOutput> finish(const link::JitterCounters& c) {
    std::vector<ReceiverOutput> out(predicted_mm_.size());
    for (std::size_t m = 0; m < out.size(); ++m) {
      out[m].predicted_mm = std::move(predicted_mm_[m]);
      out[m].truth_mm = truth_mm_;
      out[m].have = have_;
      out[m].played = c.played;
      out[m].concealed = c.concealed;
      out[m].late = c.late;
      out[m].lost = c.lost();
    }
    return out;
  }

 private:
  const Trajectory& traj_;
  core::Nanos epoch_;
  double rate_hz_;
  FanOutPredictor fan_;
  std::vector<std::vector<Vec3>> predicted_mm_;  // per method
  std::vector<Vec3> truth_mm_;
  std::vector<std::uint8_t> have_;
};

// The emulator holds about (delay + jitter) / T_s datagrams (more with duplication or a
// rate limit); sized to that, its preallocated pool stays small and the run starts fast.
std::size_t queue_capacity(const PipelineSetup& s) {
  const double per_period = (s.delay_ms + 4.0 * s.config->jitter_ms + 50.0) * 1e-3 * s.config->sample_rate_hz;
  return static_cast<std::size_t>(4.0 * per_period) + 1024;
}

// The receiving channel's refusals, and its own bounds (not the defaults) to name in the error.
void note_refused(const link::HapticChannel& receiver, PipelineOutput& out) {
  const link::RejectCounters& r = receiver.counters().reject_reasons;
  out.refused = r.rejected();
  if (out.refused == 0) return;
  std::size_t most = 0;
  for (std::size_t k = 1; k < link::kRejectReasonCount; ++k)
    if (r.by_reason[k] > r.by_reason[most]) most = k;
  const link::ValidationLimits& limits = receiver.config().limits;
  std::ostringstream s;
  s << "mostly " << link::to_string(static_cast<link::RejectReason>(most)) << "; the bounds: |p| <= "
    << limits.max_abs_position_mm << " mm per axis, |v| <= " << limits.max_speed_mm_s << " mm/s, |a| <= "
    << limits.max_acceleration_mm_s2 << " mm/s^2, |j| <= " << limits.max_jerk_mm_s3 << " mm/s^3";
  out.refused_why = s.str();
}

netem::NetemConfig netem_config(const PipelineSetup& s) { return netem::NetemConfig::parse(netem_profile(*s.config, s.delay_ms)); }

// One site's link stack (link/stack.hpp), as the hrtc builds it: the emulator on its egress
// with the run's profile and seed, and, unless the config says not to, the authenticator;
// over `wire` (offline: one end of the in-memory pair) or a socket on 127.0.0.1 (loopback).
link::LinkStackOptions stack_options(const PipelineSetup& s, core::Role role, core::DatagramTransport* wire,
                                     const std::optional<link::StackAuthentication>& auth) {
  link::LinkStackOptions o;
  o.role = role;
  if (wire != nullptr) {
    o.wire = wire;
  } else {
    o.udp.emplace().local = {0x7f000001, 0};  // the mentor's peer is "any": learnt from the trainee's first hello
  }
  o.netem = netem_config(s);
  o.netem_seed = role == core::Role::mentor ? s.seed : s.seed ^ 0xb4c4ULL;
  o.netem_queue_capacity = queue_capacity(s);
  o.authentication = auth;
  return o;
}

// The whole link: mentor channel → its stack (authenticator, emulator) → wire → trainee's
// stack → trainee channel (every method's predictor), and the reverse direction (hellos,
// clock sync, status) through the trainee's emulator with the same profile, so the
// clock-sync estimate sees a symmetric path as on a real network. `wire`: the in-memory
// pair (offline), or nullptr: the stacks open sockets (loopback).
struct Link {
  Link(const PipelineSetup& s, core::Nanos epoch, const core::Clock& clock, core::MemoryTransport* mentor_wire,
       core::MemoryTransport* trainee_wire)
      : auth(s.config->authenticate ? std::optional(link::generated_authentication(kSession)) : std::nullopt),
        mentor_stack(stack_options(s, core::Role::mentor, mentor_wire, auth), clock),
        trainee_stack(trainee_options(s, trainee_wire, auth, mentor_stack), clock),
        receiver(s, epoch),
        mentor(mentor_stack.top(), mentor_predictor, channel_config(*s.config, s.delay_ms, core::Role::mentor)),
        trainee(trainee_stack.top(), receiver.predictor(), channel_config(*s.config, s.delay_ms, core::Role::trainee),
                &receiver) {}

  static link::LinkStackOptions trainee_options(const PipelineSetup& s, core::MemoryTransport* wire,
                                                const std::optional<link::StackAuthentication>& auth,
                                                link::LinkStack& mentor_stack) {
    link::LinkStackOptions o = stack_options(s, core::Role::trainee, wire, auth);
    if (o.udp) o.udp->peer = mentor_stack.udp()->local_endpoint();
    return o;
  }

  std::optional<link::StackAuthentication> auth;  // one key for the run, both ends
  link::LinkStack mentor_stack, trainee_stack;
  Receiver receiver;
  link::RemoteStatePredictor mentor_predictor;  // the mentor receives no samples here
  link::HapticChannel mentor, trainee;
};

}  // namespace

PipelineOutput run_offline(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  const core::Nanos period = period_of(c);
  const std::size_t n = traj.position_mm.size();
  // The sender's estimates, once: every method's mentor channel sends the same states.
  std::vector<tp::MotionState> states(n);
  {
    SenderEstimator est(c, s.seed);
    for (std::size_t k = 0; k < n; ++k) states[k] = est.sample(traj.position_mm[k], k == 0 ? 0.0 : core::to_seconds(period));
  }
  core::SimulatedClock clock;
  const auto wire = core::MemoryTransport::make_pair(clock, 128);
  // As in loopback: the handshake and clock sync first, so the receiver plays the trajectory
  // from its first sample (the sender estimator's start included) and both modes see the same.
  const core::Nanos epoch = handshake_time(c, s.delay_ms);
  const auto l = std::make_unique<Link>(s, epoch, clock, wire.first.get(), wire.second.get());

  const core::Nanos end = epoch + period * static_cast<std::int64_t>(n) + max_delay_of(c, s.delay_ms) + 2 * period;
  const auto poll_all = [&](core::Nanos now) {
    l->mentor.poll(now);
    l->trainee.poll(now);
  };
  for (std::int64_t tick_index = 0;; ++tick_index) {
    const core::Nanos tick = period * tick_index;
    if (tick > end) break;
    clock.set(tick);
    if (tick >= epoch) {
      const auto k = static_cast<std::size_t>((tick - epoch) / period);
      if (k < n) (void)l->mentor.send_sample(tick, states[k]);
    }
    poll_all(tick);
    // Events between ticks (emulator releases with jitter, sync timers): jump to each.
    const core::Nanos next_tick = tick + period;
    for (;;) {
      const core::Nanos next = std::min({next_tick, l->mentor.next_event_time(), l->trainee.next_event_time()});
      if (next >= next_tick || next <= clock.now()) break;
      clock.set(next);
      poll_all(next);
    }
  }
  PipelineOutput out;
  out.sent = l->mentor.counters().samples_sent;
  out.max_delay_ms = core::to_seconds(l->trainee.jitter_buffer().max_delay()) * 1e3;
  out.receivers = l->receiver.finish(l->trainee.counters().samples);
  note_refused(l->trainee, out);
  return out;
}

PipelineOutput run_loopback(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  core::SteadyClock clock;
  const core::Nanos period = period_of(c);
  const core::Nanos epoch = clock.now() + handshake_time(c, s.delay_ms);
  const auto l = std::make_unique<Link>(s, epoch, clock, nullptr, nullptr);

  const std::size_t n = traj.position_mm.size();
  const core::Nanos end = epoch + period * static_cast<std::int64_t>(n) + max_delay_of(c, s.delay_ms) + 5 * period;
  const auto sleep_until = [&](core::Nanos t) {
    // t may be Nanos::min() (next_event_time(): "due at once"); t - now would overflow.
    const core::Nanos now = clock.now();
    if (t <= now) return;
    const core::Nanos wait = t - now;
    if (wait > std::chrono::microseconds(80)) std::this_thread::sleep_for(wait - std::chrono::microseconds(60));
    while (clock.now() < t) {
    }
  };
  // The mentor side on its own thread: one sample per period at its actual time; the
  // channels (and their emulators) polled at their next events in between.
  core::Nanos sender_late{0};  // written by the mentor's thread, read after its join
  std::uint64_t sender_bunched = 0;
  std::thread mentor_thread([&] {
    SenderEstimator est(c, s.seed);
    core::Nanos previous{0};
    std::size_t k = 0;
    for (;;) {
      const core::Nanos now = clock.now();
      if (now >= end) break;
      l->mentor.poll(now);
      const core::Nanos tick = epoch + period * static_cast<std::int64_t>(k);
      if (k < n && now >= tick) {
        sender_late = std::max(sender_late, now - tick);
        if (now - tick > period) ++sender_bunched;
        const double dt = k == 0 ? 0.0 : core::to_seconds(now - previous);
        previous = now;
        const tp::MotionState state = est.sample(traj.at(core::to_seconds(now - epoch)), dt);
        (void)l->mentor.send_sample(now, state);
        ++k;
        continue;
      }
      const core::Nanos next = std::min(k < n ? tick : end, l->mentor.next_event_time());
      sleep_until(std::min(next, now + period));
    }
  });
  // The trainee side here: poll when a datagram or a playout slot is due.
  core::Nanos receiver_late{0};
  for (core::Nanos planned{0};;) {
    const core::Nanos now = clock.now();
    if (planned > core::Nanos{0}) receiver_late = std::max(receiver_late, now - planned);
    if (now >= end) break;
    l->trainee.poll(now);
    const core::Nanos next = std::min({end, now + period, l->trainee.next_event_time()});
    // No need to wake on arrivals: the I/O thread stamps them, and poll() takes every
    // waiting datagram before it plays the slots due.
    sleep_until(next);
    planned = next;
  }
  mentor_thread.join();
  PipelineOutput out;
  out.sent = l->mentor.counters().samples_sent;
  out.max_delay_ms = core::to_seconds(l->trainee.jitter_buffer().max_delay()) * 1e3;
  out.sender_late_max_ms = core::to_seconds(sender_late) * 1e3;
  out.sender_bunched = sender_bunched;
  out.receiver_late_max_ms = core::to_seconds(receiver_late) * 1e3;
  out.receivers = l->receiver.finish(l->trainee.counters().samples);
  note_refused(l->trainee, out);
  return out;
}

}  // namespace telementor::sweep
