#include "telementor/sweep/pipeline.hpp"

#include <utility>  // before Asio (GCC 12 + Boost 1.74, see the toolchain notes)

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "telementor/hrtc/asio_udp_transport.hpp"
#include "telementor/hrtc/haptic_channel.hpp"
#include "telementor/hrtc/memory_transport.hpp"
#include "telementor/hrtc/site.hpp"
#include "telementor/hrtc/state_predictor.hpp"
#include "telementor/netem/netem.hpp"
#include "telementor/predictor/latency_aware.hpp"
#include "telementor/predictor/sensor.hpp"

namespace telementor::sweep {

namespace tp = telementor::predictor;

namespace {

constexpr std::uint64_t kSession = 0x5eeb;

// `auto` behind the jitter buffer's predictor seam; the horizon is the buffer's T_d^max.
class AutoStatePredictor final : public link::StatePredictor {
 public:
  explicit AutoStatePredictor(const tp::LatencyAwareConfig& c) : p_(c) {}
  void reset() noexcept override { p_.reset(); }
  void observe(double t_s, const tp::MotionState& s) noexcept override { (void)p_.observe(t_s, s); }
  [[nodiscard]] tp::MotionState predict(double t_s) const noexcept override { return p_.predict(t_s); }
  void set_horizon(double s) noexcept { p_.set_horizon(s); }

 private:
  tp::LatencyAwarePredictor p_;
};

Nanos period_of(const SweepConfig& c) { return from_seconds(1.0 / c.sample_rate_hz); }

Nanos max_delay_of(const SweepConfig& c, double delay_ms) {
  return from_seconds((delay_ms + c.jitter_ms + c.margin_ms) * 1e-3);
}

// The sender's measurement and estimation: sensor noise on the true position, then the
// HRTC's own estimator (hrtc::make_estimator "kf4", resolution Δ = the noise half-width).
class SenderEstimator {
 public:
  SenderEstimator(const SweepConfig& c, std::uint64_t seed) : noise_(c.noise_mm, seed * 0x9e3779b97f4a7c15ULL + 17) {
    hrtc::HrtcConfig hc;
    hc.servo.estimator = "kf4";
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

link::HapticChannelConfig channel_config(const SweepConfig& c, double delay_ms, link::Role role) {
  link::HapticChannelConfig cc;
  cc.role = role;
  cc.session_id = kSession;
  cc.sample_period = period_of(c);
  cc.jitter.mode = link::DelayBudgetMode::preset;
  cc.jitter.preset_max_delay = max_delay_of(c, delay_ms);
  // A preset budget never grows, so the playout ring only needs to cover it (+ M·T_s):
  // a smaller ring makes the 250 links of a default sweep cheaper to set up.
  cc.jitter.max_max_delay = cc.jitter.preset_max_delay + std::chrono::milliseconds(10);
  cc.jitter.capacity = static_cast<std::size_t>((cc.jitter.max_max_delay + cc.sample_period * (cc.jitter.max_missing_steps + 2)) /
                                                cc.sample_period) + 16;
  return cc;
}

// One method's receive side: the trainee's channel predictor, recording its playout.
class Receiver final : public link::PlayoutSink {
 public:
  Receiver(const PipelineSetup& s, const MethodSpec& method, Nanos epoch)
      : traj_(*s.trajectory), epoch_(epoch), rate_hz_(s.config->sample_rate_hz) {
    tp::RemotePredictorConfig pc = s.config->predictor;
    if (method.fixed) {
      pc.method = *method.fixed;
      predictor_ = std::make_unique<link::RemoteStatePredictor>(pc);
    } else {
      tp::LatencyAwareConfig lc = s.config->auto_predictor;
      lc.base = pc;
      auto a = std::make_unique<AutoStatePredictor>(lc);
      auto_ = a.get();
      predictor_ = std::move(a);
    }
    const std::size_t n = traj_.position_mm.size();
    out_.predicted_mm.assign(n, Vec3::Zero());
    out_.truth_mm.assign(n, Vec3::Zero());
    out_.have.assign(n, 0);
  }
  [[nodiscard]] link::StatePredictor& predictor() noexcept { return *predictor_; }
  void set_horizon(Nanos max_delay) noexcept {
    if (auto_ != nullptr) auto_->set_horizon(to_seconds(max_delay));
  }

  void on_frame(const link::PlayoutFrame& f) noexcept override {
    // The frame is the remote state for sender instant send_time + T_d^max.
    const double t = to_seconds(f.send_time + f.max_delay - epoch_);
    const double k = std::round(t * rate_hz_);
    if (k < 0.0 || k >= static_cast<double>(out_.have.size())) return;
    const auto i = static_cast<std::size_t>(k);
    out_.predicted_mm[i] = f.state.position_mm;
    out_.truth_mm[i] = traj_.at(t);
    out_.have[i] = 1;
  }
  void on_max_delay_changed(Nanos, Nanos new_value, Nanos) noexcept override { set_horizon(new_value); }

  ReceiverOutput finish(const link::JitterCounters& c) {
    out_.played = c.played;
    out_.concealed = c.concealed;
    out_.late = c.late;
    out_.lost = c.lost();
    return std::move(out_);
  }

 private:
  const Trajectory& traj_;
  Nanos epoch_;
  double rate_hz_;
  std::unique_ptr<link::StatePredictor> predictor_;
  AutoStatePredictor* auto_ = nullptr;
  ReceiverOutput out_;
};

// The emulator holds about (delay + jitter) / T_s datagrams (more with duplication or a
// rate limit); sized to that, its preallocated pool stays small and the run starts fast.
std::size_t queue_capacity(const PipelineSetup& s) {
  const double per_period = (s.delay_ms + 4.0 * s.config->jitter_ms + 50.0) * 1e-3 * s.config->sample_rate_hz;
  return static_cast<std::size_t>(4.0 * per_period) + 1024;
}

netem::NetemConfig netem_config(const PipelineSetup& s) { return netem::NetemConfig::parse(netem_profile(*s.config, s.delay_ms)); }

// One method's whole link: mentor channel → emulator → wire → trainee channel, and the
// reverse direction (hellos, clock sync, status) through its own emulator with the same
// profile, so the clock-sync estimate sees a symmetric path as on a real network.
template <class Wire>
struct Link {
  Link(const PipelineSetup& s, const MethodSpec& m, Nanos epoch, const Clock& clock, Wire wire)
      : wire_ends(std::move(wire)),
        forward(*wire_ends.first, netem_config(s), s.seed, clock, queue_capacity(s)),
        backward(*wire_ends.second, netem_config(s), s.seed ^ 0xb4c4ULL, clock, queue_capacity(s)),
        receiver(s, m, epoch),
        mentor(forward, mentor_predictor, channel_config(*s.config, s.delay_ms, link::Role::mentor)),
        trainee(backward, receiver.predictor(), channel_config(*s.config, s.delay_ms, link::Role::trainee), &receiver) {
    receiver.set_horizon(trainee.jitter_buffer().max_delay());
  }
  Wire wire_ends;
  netem::NetemTransport forward, backward;
  Receiver receiver;
  link::RemoteStatePredictor mentor_predictor;  // the mentor receives no samples here
  link::HapticChannel mentor, trainee;
};

}  // namespace

PipelineOutput run_offline(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  const Nanos period = period_of(c);
  const std::size_t n = traj.position_mm.size();
  // The sender's estimates, once: every method's mentor channel sends the same states.
  std::vector<tp::MotionState> states(n);
  {
    SenderEstimator est(c, s.seed);
    for (std::size_t k = 0; k < n; ++k) states[k] = est.sample(traj.position_mm[k], k == 0 ? 0.0 : to_seconds(period));
  }
  SimulatedClock clock;
  using Wire = std::pair<std::unique_ptr<MemoryTransport>, std::unique_ptr<MemoryTransport>>;
  std::vector<std::unique_ptr<Link<Wire>>> links;
  for (const MethodSpec& m : s.methods)
    links.push_back(std::make_unique<Link<Wire>>(s, m, Nanos{0}, clock, MemoryTransport::make_pair(clock, 128)));

  const Nanos end = period * static_cast<std::int64_t>(n) + max_delay_of(c, s.delay_ms) + 2 * period;
  const auto poll_all = [&](Nanos now) {
    for (auto& l : links) {
      l->mentor.poll(now);
      l->trainee.poll(now);
    }
  };
  for (std::size_t k = 0;; ++k) {
    const Nanos tick = period * static_cast<std::int64_t>(k);
    if (tick > end) break;
    clock.set(tick);
    if (k < n)
      for (auto& l : links) (void)l->mentor.send_sample(tick, states[k]);
    poll_all(tick);
    // Events between ticks (emulator releases with jitter, sync timers): jump to each.
    const Nanos next_tick = tick + period;
    for (;;) {
      Nanos next = next_tick;
      for (auto& l : links) next = std::min({next, l->mentor.next_event_time(), l->trainee.next_event_time()});
      if (next >= next_tick || next <= clock.now()) break;
      clock.set(next);
      poll_all(next);
    }
  }
  PipelineOutput out;
  out.sent = links.front()->mentor.counters().samples_sent;
  out.max_delay_ms = to_seconds(links.front()->trainee.jitter_buffer().max_delay()) * 1e3;
  for (auto& l : links) out.receivers.push_back(l->receiver.finish(l->trainee.counters().samples));
  return out;
}

PipelineOutput run_loopback(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  SteadyClock clock;
  using Wire = std::pair<std::unique_ptr<link::AsioUdpTransport>, std::unique_ptr<link::AsioUdpTransport>>;
  const auto udp_pair = [&] {
    link::AsioUdpConfig mentor_cfg;  // peer "any": learnt from the trainee's first hello
    mentor_cfg.local = {0x7f000001, 0};
    auto mentor_end = std::make_unique<link::AsioUdpTransport>(mentor_cfg, clock);
    link::AsioUdpConfig trainee_cfg;
    trainee_cfg.local = {0x7f000001, 0};
    trainee_cfg.peer = mentor_end->local_endpoint();
    auto trainee_end = std::make_unique<link::AsioUdpTransport>(trainee_cfg, clock);
    return Wire{std::move(mentor_end), std::move(trainee_end)};
  };
  const Nanos period = period_of(c);
  // Time for the handshake before the trajectory starts, so the scored part is all played.
  const Nanos epoch = clock.now() + std::chrono::milliseconds(300) + 3 * max_delay_of(c, s.delay_ms);
  std::vector<std::unique_ptr<Link<Wire>>> links;
  for (const MethodSpec& m : s.methods) links.push_back(std::make_unique<Link<Wire>>(s, m, epoch, clock, udp_pair()));

  const std::size_t n = traj.position_mm.size();
  const Nanos end = epoch + period * static_cast<std::int64_t>(n) + max_delay_of(c, s.delay_ms) + 5 * period;
  const auto sleep_until = [&](Nanos t) {
    // t may be Nanos::min() (next_event_time(): "due at once"); t - now would overflow.
    const Nanos now = clock.now();
    if (t <= now) return;
    const Nanos wait = t - now;
    if (wait > std::chrono::microseconds(80)) std::this_thread::sleep_for(wait - std::chrono::microseconds(60));
    while (clock.now() < t) {
    }
  };
  // The mentor side on its own thread: one sample per period at its actual time; the
  // channels (and their emulators) polled at their next events in between.
  std::thread mentor_thread([&] {
    SenderEstimator est(c, s.seed);
    Nanos previous{0};
    std::size_t k = 0;
    for (;;) {
      const Nanos now = clock.now();
      if (now >= end) break;
      for (auto& l : links) l->mentor.poll(now);
      const Nanos tick = epoch + period * static_cast<std::int64_t>(k);
      if (k < n && now >= tick) {
        const double dt = k == 0 ? 0.0 : to_seconds(now - previous);
        previous = now;
        const tp::MotionState state = est.sample(traj.at(to_seconds(now - epoch)), dt);
        for (auto& l : links) (void)l->mentor.send_sample(now, state);
        ++k;
        continue;
      }
      Nanos next = k < n ? tick : end;
      for (auto& l : links) next = std::min(next, l->mentor.next_event_time());
      sleep_until(std::min(next, now + period));
    }
  });
  // The trainee side here: poll when a datagram or a playout slot is due.
  for (;;) {
    const Nanos now = clock.now();
    if (now >= end) break;
    for (auto& l : links) l->trainee.poll(now);
    Nanos next = std::min(end, now + period);
    for (auto& l : links) next = std::min(next, l->trainee.next_event_time());
    // No need to wake on arrivals: the I/O thread stamps them, and poll() takes every
    // waiting datagram before it plays the slots due.
    sleep_until(next);
  }
  mentor_thread.join();
  PipelineOutput out;
  out.sent = links.front()->mentor.counters().samples_sent;
  out.max_delay_ms = to_seconds(links.front()->trainee.jitter_buffer().max_delay()) * 1e3;
  for (auto& l : links) out.receivers.push_back(l->receiver.finish(l->trainee.counters().samples));
  return out;
}

}  // namespace telementor::sweep
