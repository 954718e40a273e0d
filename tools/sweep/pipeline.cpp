#include "telementor/sweep/pipeline.hpp"

#include <utility>  // before Asio (GCC 12 + Boost 1.74, see the toolchain notes)

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "telementor/hrtc/asio_udp_transport.hpp"
#include "telementor/hrtc/jitter_buffer.hpp"
#include "telementor/hrtc/link_codec.hpp"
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

// The sender: sensor noise on the true position, the HRTC's own estimator, the wire codec.
class Sender {
 public:
  Sender(const SweepConfig& c, std::uint64_t seed) : noise_(c.noise_mm, seed * 0x9e3779b97f4a7c15ULL + 17) {
    hrtc::HrtcConfig hc;
    hc.servo.estimator = "kf4";
    hc.device.sensor = "grid";  // only its step is read: resolution Δ = step/2 = the noise half-width
    hc.device.grid_step_mm = 2.0 * std::max(c.noise_mm, 1e-3);
    const hrtc::GridSensor sensor(Vec3::Constant(hc.device.grid_step_mm));
    estimator_ = hrtc::make_estimator(hc, sensor);
    message_.session_id = kSession;
    message_.sender = link::Role::mentor;
    message_.kind = link::MessageKind::sample;
  }
  // Encodes the sample taken at send_time of the true position; dt_s since the previous one.
  std::span<const std::byte> sample(Nanos send_time, const Vec3& true_mm, double dt_s) noexcept {
    const Vec3 measured = true_mm + noise_.vector();
    message_.sample.sequence = ++sequence_;
    message_.sample.send_time = send_time;
    message_.sample.state = estimator_->update(measured, dt_s);
    const std::size_t n = encoder_.encode(message_, buffer_);
    return {buffer_.data(), n};
  }
  [[nodiscard]] std::uint64_t sent() const noexcept { return sequence_; }

 private:
  tp::UniformNoise noise_;
  std::unique_ptr<hrtc::MotionEstimator> estimator_;
  link::Encoder encoder_;
  link::Message message_;
  std::array<std::byte, link::kMaxWireBytes> buffer_{};
  std::uint64_t sequence_ = 0;
};

// One method's receive side: jitter buffer + predictor, recording its playout.
class Receiver final : public link::PlayoutSink {
 public:
  Receiver(const PipelineSetup& s, const MethodSpec& method, Nanos epoch)
      : traj_(*s.trajectory), epoch_(epoch), rate_hz_(s.config->sample_rate_hz) {
    tp::RemotePredictorConfig pc = s.config->predictor;
    if (method.fixed) {
      pc.method = *method.fixed;
      predictor_ = std::make_unique<link::RemoteStatePredictor>(pc);
    } else {
      tp::LatencyAwareConfig lc;
      lc.base = pc;
      predictor_ = std::make_unique<AutoStatePredictor>(lc);
    }
    link::JitterBufferConfig jc;
    jc.sample_period = period_of(*s.config);
    jc.mode = link::DelayBudgetMode::preset;
    jc.preset_max_delay = max_delay_of(*s.config, s.delay_ms);
    buffer_ = std::make_unique<link::JitterBuffer>(jc, *predictor_);
    if (auto* a = dynamic_cast<AutoStatePredictor*>(predictor_.get())) a->set_horizon(to_seconds(buffer_->max_delay()));
    buffer_->set_clock_offset(Nanos{0});  // one host clock: sender and receiver agree
    buffer_->set_clock_offset_valid(true);
    const std::size_t n = traj_.position_mm.size();
    out_.predicted_mm.assign(n, Vec3::Zero());
    out_.truth_mm.assign(n, Vec3::Zero());
    out_.have.assign(n, 0);
  }
  void start(Nanos now) noexcept { buffer_->start(now); }
  void on_sample(const link::SampleMessage& m, Nanos rx) noexcept { (void)buffer_->on_sample(m, rx); }
  void advance(Nanos now) noexcept {
    buffer_->advance(now, *this);
    if (!buffer_->playing()) buffer_->start(now);  // Case II timeout: resume as a fresh session would
  }
  [[nodiscard]] Nanos next_due() const noexcept { return buffer_->next_due(); }
  [[nodiscard]] Nanos max_delay() const noexcept { return buffer_->max_delay(); }

  void on_frame(const link::PlayoutFrame& f) noexcept override {
    // The frame is the remote state for instant send_time + T_d^max (sender clock = ours).
    const double t = to_seconds(f.send_time + f.max_delay - epoch_);
    const double k = std::round(t * rate_hz_);
    if (k < 0.0 || k >= static_cast<double>(out_.have.size())) return;
    const auto i = static_cast<std::size_t>(k);
    out_.predicted_mm[i] = f.state.position_mm;
    out_.truth_mm[i] = traj_.at(t);
    out_.have[i] = 1;
  }

  ReceiverOutput finish() {
    const link::JitterCounters& c = buffer_->counters();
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
  std::unique_ptr<link::JitterBuffer> buffer_;
  ReceiverOutput out_;
};

// Decodes everything waiting on `rx` and hands the samples to every receiver.
void drain(DatagramTransport& rx, link::Decoder& decoder, std::vector<std::unique_ptr<Receiver>>& receivers) {
  std::array<std::byte, kMaxDatagramBytes> buf{};
  link::Message msg;
  DatagramInfo info;
  while (!rx.receive(buf, info)) {
    if (decoder.decode({buf.data(), info.size}, msg, info.truncated) != link::RejectReason::accepted) continue;
    if (msg.kind != link::MessageKind::sample) continue;
    for (auto& r : receivers) r->on_sample(msg.sample, info.rx_time);
  }
}

// The emulator holds about (delay + jitter) / T_s datagrams (more with duplication or a
// rate limit); sized to that, its preallocated pool stays small and the run starts fast.
std::size_t queue_capacity(const PipelineSetup& s) {
  const double per_period = (s.delay_ms + 4.0 * s.config->jitter_ms + 50.0) * 1e-3 * s.config->sample_rate_hz;
  return static_cast<std::size_t>(4.0 * per_period) + 1024;
}

netem::NetemConfig netem_config(const PipelineSetup& s) { return netem::NetemConfig::parse(netem_profile(*s.config, s.delay_ms)); }

}  // namespace

PipelineOutput run_offline(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  SimulatedClock clock;
  // Everything sent in one period is received in the same period: a small ring suffices.
  auto [tx_end, rx_end] = MemoryTransport::make_pair(clock, 256);
  netem::NetemTransport net(*tx_end, netem_config(s), s.seed, clock, queue_capacity(s));
  Sender sender(c, s.seed);
  link::Decoder decoder(link::PeerExpectation{kSession, link::Role::mentor});
  std::vector<std::unique_ptr<Receiver>> receivers;
  for (const MethodSpec& m : s.methods) receivers.push_back(std::make_unique<Receiver>(s, m, Nanos{0}));
  for (auto& r : receivers) r->start(Nanos{0});

  const Nanos period = period_of(c);
  const std::size_t n = traj.position_mm.size();
  const std::size_t tail = static_cast<std::size_t>(receivers.front()->max_delay() / period) + 2;
  for (std::size_t k = 0; k < n + tail; ++k) {
    const Nanos now = period * static_cast<std::int64_t>(k);
    clock.set(now);
    if (k < n) {
      const auto bytes = sender.sample(now, traj.position_mm[k], k == 0 ? 0.0 : to_seconds(period));
      (void)net.send(bytes);
    } else {
      net.poll();
    }
    drain(*rx_end, decoder, receivers);
    for (auto& r : receivers) r->advance(now);
  }
  PipelineOutput out;
  out.sent = sender.sent();
  out.max_delay_ms = to_seconds(receivers.front()->max_delay()) * 1e3;
  for (auto& r : receivers) out.receivers.push_back(r->finish());
  return out;
}

PipelineOutput run_loopback(const PipelineSetup& s) {
  const SweepConfig& c = *s.config;
  const Trajectory& traj = *s.trajectory;
  SteadyClock clock;
  link::AsioUdpConfig rx_cfg;
  rx_cfg.local = {0x7f000001, 0};
  link::AsioUdpTransport rx(rx_cfg, clock);
  link::AsioUdpConfig tx_cfg;
  tx_cfg.local = {0x7f000001, 0};
  tx_cfg.peer = rx.local_endpoint();
  link::AsioUdpTransport tx(tx_cfg, clock);
  netem::NetemTransport net(tx, netem_config(s), s.seed, clock, queue_capacity(s));

  const Nanos period = period_of(c);
  const Nanos epoch = clock.now() + std::chrono::milliseconds(20);
  link::Decoder decoder(link::PeerExpectation{kSession, link::Role::mentor});
  std::vector<std::unique_ptr<Receiver>> receivers;
  for (const MethodSpec& m : s.methods) receivers.push_back(std::make_unique<Receiver>(s, m, epoch));
  for (auto& r : receivers) r->start(clock.now());

  const std::size_t n = traj.position_mm.size();
  std::atomic<bool> sender_done{false};
  std::uint64_t sent = 0;
  // The sender thread: one sample per period at its actual time, the emulator polled between.
  std::thread sender_thread([&] {
    Sender sender(c, s.seed);
    Nanos previous{0};
    const auto sleep_until = [&](Nanos t) {
      const Nanos wait = t - clock.now();
      if (wait > std::chrono::microseconds(60)) std::this_thread::sleep_for(wait - std::chrono::microseconds(50));
      while (clock.now() < t) {
      }
    };
    for (std::size_t k = 0; k < n; ++k) {
      const Nanos tick = epoch + period * static_cast<std::int64_t>(k);
      while (clock.now() < tick) {
        sleep_until(std::min(tick, net.next_event_time()));
        net.poll();
      }
      const Nanos now = clock.now();
      const double dt = k == 0 ? 0.0 : to_seconds(now - previous);
      previous = now;
      (void)net.send(sender.sample(now, traj.at(to_seconds(now - epoch)), dt));
    }
    while (net.queued() > 0) {
      sleep_until(net.next_event_time());
      net.poll();
    }
    sent = sender.sent();
    sender_done.store(true, std::memory_order_release);
  });
  const Nanos tail = receivers.front()->max_delay() + std::chrono::milliseconds(10);
  Nanos done_at = Nanos::max();
  for (;;) {
    const Nanos now = clock.now();
    drain(rx, decoder, receivers);
    for (auto& r : receivers) r->advance(clock.now());
    if (done_at == Nanos::max() && sender_done.load(std::memory_order_acquire)) done_at = now + tail;
    if (now >= done_at) break;
    Nanos next = now + std::chrono::milliseconds(1);
    for (auto& r : receivers) next = std::min(next, r->next_due());
    if (next > clock.now()) rx.wait_readable(next - clock.now());
  }
  sender_thread.join();
  PipelineOutput out;
  out.sent = sent;
  out.max_delay_ms = to_seconds(receivers.front()->max_delay()) * 1e3;
  for (auto& r : receivers) out.receivers.push_back(r->finish());
  return out;
}

}  // namespace telementor::sweep
