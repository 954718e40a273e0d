#include "telementor/error.hpp"
#include "telementor/hrtc/simulated_pair.hpp"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "telementor/core/memory_transport.hpp"
#include "telementor/hrtc/site.hpp"

#include "telementor/link/inline_link.hpp"
#include "telementor/netem/config.hpp"

namespace telementor::hrtc {

namespace {
core::Nanos ms(double v) { return core::from_seconds(v * 1e-3); }

// One site's stack over its end of the in-memory wire.
std::unique_ptr<link::LinkStack> site_stack(const HrtcConfig& c, core::DatagramTransport& wire,
                                            const std::optional<security::SessionKey>& key, const core::Clock& clock) {
  link::LinkStackOptions o = link_stack_options(c, key);
  o.wire = &wire;
  return std::make_unique<link::LinkStack>(o, clock);
}

// Scores one site over the scored ticks.
struct SiteScore final : TickObserver {
  void on_tick(const TickState& t) noexcept override {
    if (!scoring) return;
    ++ticks;
    force2 += t.sent_n.squaredNorm();
    if (t.remote.status == core::LinkState::up) ++up;
    last_counters = t.remote.counters;
    last_remote = t.remote;
  }
  // The view of the remote against the remote's truth at the same tick.
  void score_remote(const SimulatedDevice& remote) noexcept {
    if (!scoring || last_remote.status != core::LinkState::up) return;
    const Vec3 ep = last_remote.state.position_mm - remote.true_position_mm();
    const Vec3 ev = last_remote.state.velocity_mm_s - remote.true_velocity_mm_s();
    pos2 += ep.cwiseProduct(ep);
    vel2 += ev.cwiseProduct(ev);
    ++remote_n;
  }
  link::RemoteView last_remote{};
  Vec3 pos2 = Vec3::Zero(), vel2 = Vec3::Zero();
  std::uint64_t remote_n = 0;
  bool scoring = false;
  std::uint64_t ticks = 0, up = 0;
  double force2 = 0.0;
  link::LinkCounters last_counters{};
};

SimulatedSiteResult result_of(Site& site, const SiteScore& score, const link::InlineLink& link) {
  SimulatedSiteResult r;
  r.max_force_n = site.device().counters().max_sent_n;
  r.force_limit_n = site.device().force_limit_n();
  r.clamped = site.device().counters().clamped;
  r.rms_force_n = score.ticks > 0 ? std::sqrt(score.force2 / static_cast<double>(score.ticks)) : 0.0;
  r.link = score.last_counters;
  r.max_delay_ms = core::to_seconds(link.max_delay()) * 1e3;
  r.up_fraction = score.ticks > 0 ? static_cast<double>(score.up) / static_cast<double>(score.ticks) : 0.0;
  r.report.role = std::string(to_string(site.config().role));
  r.report.name = site.config().name;
  r.report.rate_hz = site.config().servo.rate_hz;
  r.report.ticks = site.loop().ticks();
  r.report.device = std::string(site.device().name());
  r.report.force_limit_n = r.force_limit_n;
  r.report.device_counters = site.device().counters();
  r.report.faults = site.loop().faults();
  r.report.predictor = std::string(predictor::to_string(site.loop().link().method()));
  r.report.link_status = std::string(core::to_string(site.loop().last().remote.status));
  r.report.delay_ms = site.controller().filtered_delay_ms();
  r.report.link = score.last_counters;
  r.report.peer_starving_ticks = site.controller().peer_starving_ticks();
  add_passivity(r.report, site.passivity(), site.oscillation());
  if (score.remote_n > 0) {
    r.remote_position_error_mm = (score.pos2 / static_cast<double>(score.remote_n)).cwiseSqrt();
    r.remote_velocity_error_mm_s = (score.vel2 / static_cast<double>(score.remote_n)).cwiseSqrt();
  }
  return r;
}
}  // namespace

link::HapticLinkConfig haptic_link_config(const HrtcConfig& c) {
  link::HapticLinkConfig lc;
  lc.channel.role = c.role == core::Role::mentor ? core::Role::mentor : core::Role::trainee;
  lc.channel.sample_period = c.servo.thread.period;
  lc.send_from = c.network.send_from;
  lc.channel.hello_interval = core::from_seconds(std::min(c.network.handshake_timeout_s, 0.2));
  const JitterBufferSection& j = c.jitter_buffer;
  link::JitterBufferConfig& jb = lc.channel.jitter;
  jb.mode = j.measured ? link::DelayBudgetMode::measured : link::DelayBudgetMode::preset;
  jb.preset_max_delay = ms(j.preset_max_delay_ms);
  jb.percentile = j.percentile;
  jb.margin = ms(j.margin_ms);
  jb.hysteresis = ms(j.hysteresis_ms);
  jb.window = static_cast<std::size_t>(j.window);
  jb.min_samples = static_cast<std::size_t>(j.min_samples);
  jb.update_interval = ms(j.update_interval_ms);
  jb.min_max_delay = ms(j.min_max_delay_ms);
  jb.max_max_delay = ms(j.max_max_delay_ms);
  jb.max_missing_steps = j.max_missing_steps;
  jb.capacity = static_cast<std::size_t>(j.capacity);
  lc.predictor = c.predictor.config;
  lc.prediction_bandwidth_hz = c.predictor.bandwidth_hz;
  lc.prediction_bandwidth_cycles = c.predictor.bandwidth_cycles;
  return lc;
}

link::LinkStackOptions link_stack_options(const HrtcConfig& c, const std::optional<security::SessionKey>& key) {
  link::LinkStackOptions o;
  o.role = c.role == core::Role::mentor ? core::Role::mentor : core::Role::trainee;
  if (!c.emulator.resolved.empty()) {
    const std::filesystem::path base =
        c.source.empty() ? std::filesystem::path{} : std::filesystem::path(c.source).parent_path();
    o.netem = netem::NetemConfig::parse(c.emulator.resolved, base);
    o.netem_seed = c.emulator.seed;
  }
  if (c.network.authenticate) {
    if (!key) throw InvalidArgument("link stack: network.authenticate is true but no session key was given");
    link::StackAuthentication a;
    a.key = *key;
    a.session_id = c.network.session_id;
    a.key_id = c.network.key_id;
    o.authentication = a;
  }
  return o;
}

SimulatedPairResult run_simulated_pair(const HrtcConfig& mc, const HrtcConfig& tc, const SimulatedPairOptions& o) {
  if (mc.role != core::Role::mentor || tc.role != core::Role::trainee)
    throw InvalidArgument("simulated pair: needs a mentor config and a trainee config");
  if (mc.servo.thread.period != tc.servo.thread.period)
    throw InvalidArgument("simulated pair: both sites must run at the same servo rate");
  if (!(o.duration_s > o.skip_s) || o.skip_s < 0.0)
    throw InvalidArgument("simulated pair: duration_s must be > skip_s >= 0");
  core::SimulatedClock clock;
  auto wire = core::MemoryTransport::make_pair(clock, 1 << 14);
  // Both sites in one process: one key made for the run stands for the key file they share.
  std::optional<security::SessionKey> key;
  if (mc.network.authenticate || tc.network.authenticate) key = security::SessionKey::generate();
  const auto mentor_stack = site_stack(mc, *wire.first, key, clock);
  const auto trainee_stack = site_stack(tc, *wire.second, key, clock);
  link::InlineLink mentor_link(mentor_stack->top(), haptic_link_config(mc));
  link::InlineLink trainee_link(trainee_stack->top(), haptic_link_config(tc));
  SiteScore mentor_score, trainee_score;
  Site mentor(mc, mentor_link, &mentor_score);
  Site trainee(tc, trainee_link, &trainee_score);
  if (mentor.simulated() == nullptr || trainee.simulated() == nullptr)
    throw InvalidArgument("simulated pair: both devices must be simulated");

  const core::Nanos period = mc.servo.thread.period;
  const auto ticks = static_cast<std::uint64_t>(std::llround(o.duration_s / core::to_seconds(period)));
  const core::Nanos skip = core::from_seconds(o.skip_s);
  Vec3 sum2 = Vec3::Zero();
  std::uint64_t n = 0;
  run_simulated(mentor.loop(), clock, period, ticks, nullptr, [&](core::Nanos now) {
    trainee.loop().tick(now);
    const bool scoring = now >= skip;
    mentor_score.scoring = trainee_score.scoring = scoring;
    if (!scoring) return;
    mentor_score.score_remote(*trainee.simulated());
    trainee_score.score_remote(*mentor.simulated());
    const Vec3 e = mentor.simulated()->true_position_mm() - trainee.simulated()->true_position_mm();
    sum2 += e.cwiseProduct(e);
    ++n;
  });
  SimulatedPairResult r;
  r.scored_ticks = n;
  if (n > 0) r.tracking_rmse_mm = (sum2 / static_cast<double>(n)).cwiseSqrt();
  r.mentor = result_of(mentor, mentor_score, mentor_link);
  r.trainee = result_of(trainee, trainee_score, trainee_link);
  return r;
}

}  // namespace telementor::hrtc
