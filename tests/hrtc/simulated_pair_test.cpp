// The whole two-site session in simulated time (run_simulated_pair): the same Site, link,
// jitter buffer, predictor and emulator code as the hrtc processes, deterministic.
#include "telementor/error.hpp"
#include "telementor/hrtc/simulated_pair.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

const std::filesystem::path kConfigs = std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "configs";

std::vector<ConfigOverride> overrides(const std::string& netem, const std::string& method,
                                      const char* extra_env = nullptr) {
  std::vector<ConfigOverride> o{{"emulator.netem", netem}, {"predictor.method", method}};
  // TELEMENTOR_SIM_SET="a.b=1;c.d=2": exploration knobs for a developer running this test.
  if (const char* env = extra_env != nullptr ? std::getenv(extra_env) : nullptr) {
    std::stringstream ss(env);
    std::string kv;
    while (std::getline(ss, kv, ';')) {
      const auto eq = kv.find('=');
      if (eq != std::string::npos) o.push_back({kv.substr(0, eq), kv.substr(eq + 1)});
    }
  }
  return o;
}

SimulatedPairResult session(const std::string& method, const std::string& netem, double duration_s = 8.0) {
  const HrtcConfig mc = load_config(kConfigs / "mentor.yaml", overrides(netem, method, "TELEMENTOR_SIM_MENTOR_SET"));
  const HrtcConfig tc = load_config(kConfigs / "trainee.yaml", overrides(netem, method, "TELEMENTOR_SIM_TRAINEE_SET"));
  SimulatedPairOptions o;
  o.duration_s = duration_s;
  o.skip_s = 2.0;
  return run_simulated_pair(mc, tc, o);
}

double sum(const Vec3& v) { return v.x() + v.y() + v.z(); }

void report(const char* name, const SimulatedPairResult& r) {
  std::printf("%-12s rmse x %.3f y %.3f z %.3f mm | force rms/max/clamped mentor %.3f/%.3f/%llu trainee %.3f/%.3f/%llu | "
              "Td mentor %.1f trainee %.1f ms | up %.3f/%.3f\n",
              name, r.tracking_rmse_mm.x(), r.tracking_rmse_mm.y(), r.tracking_rmse_mm.z(), r.mentor.rms_force_n,
              r.mentor.max_force_n, static_cast<unsigned long long>(r.mentor.clamped), r.trainee.rms_force_n,
              r.trainee.max_force_n, static_cast<unsigned long long>(r.trainee.clamped), r.mentor.max_delay_ms,
              r.trainee.max_delay_ms, r.mentor.up_fraction, r.trainee.up_fraction);
  std::printf("             view error pos mentor %.2f %.2f %.2f trainee %.2f %.2f %.2f mm | vel mentor %.0f %.0f %.0f trainee %.0f %.0f %.0f mm/s\n",
              r.mentor.remote_position_error_mm.x(), r.mentor.remote_position_error_mm.y(),
              r.mentor.remote_position_error_mm.z(), r.trainee.remote_position_error_mm.x(),
              r.trainee.remote_position_error_mm.y(), r.trainee.remote_position_error_mm.z(),
              r.mentor.remote_velocity_error_mm_s.x(), r.mentor.remote_velocity_error_mm_s.y(),
              r.mentor.remote_velocity_error_mm_s.z(), r.trainee.remote_velocity_error_mm_s.x(),
              r.trainee.remote_velocity_error_mm_s.y(), r.trainee.remote_velocity_error_mm_s.z());
}

// Every predictor keeps the two-site loop stable at 50 ± 10 ms with 2 % loss: no force ever
// reaches the clamp (an unstable loop saturates it within a second), the link stays up.
TEST(SimulatedPair, EveryPredictorKeepsTheLoopStable) {
  const std::string netem = "delay 50ms 10ms distribution normal loss random 2%";
  for (const char* m : {"none", "first-order", "kf4", "adaptive"}) {
    if (const char* only = std::getenv("TELEMENTOR_SIM_ONLY"); only != nullptr && std::string(only) != m) continue;
    const SimulatedPairResult r = session(m, netem);
    report(m, r);
    EXPECT_GT(r.trainee.up_fraction, 0.99) << m;
    EXPECT_EQ(r.trainee.clamped, 0u) << m;
    EXPECT_EQ(r.mentor.clamped, 0u) << m;
    EXPECT_LE(r.trainee.max_force_n, r.trainee.force_limit_n) << m;
    // The letters are 40 mm tall: a trainee that did not follow would be off by tens of mm.
    for (int a = 0; a < 3; ++a) EXPECT_LT(r.tracking_rmse_mm[a], 8.0) << m << " axis " << a;
  }
}

// The point of the predictor (§3.6.2): with the delay compensated, the trainee follows the
// mentor more closely than with the delayed state alone, at short and long delays.
TEST(SimulatedPair, AdaptivePredictionBeatsNoneAtShortAndLongDelays) {
  for (const char* netem : {"delay 20ms 4ms distribution normal loss random 2%",
                            "delay 50ms 10ms distribution normal loss random 2%",
                            "delay 100ms 20ms distribution normal loss random 2%"}) {
    const SimulatedPairResult none = session("none", netem, 6.0);
    const SimulatedPairResult adaptive = session("adaptive", netem, 6.0);
    report("none", none);
    report("adaptive", adaptive);
    EXPECT_LT(sum(adaptive.tracking_rmse_mm), 0.9 * sum(none.tracking_rmse_mm)) << netem;
    EXPECT_EQ(adaptive.trainee.clamped + adaptive.mentor.clamped, 0u) << netem;
  }
}

// Without the band limit, the cubic extrapolation over T_d^max has a gain of tens at
// 10 Hz and the same loop saturates the forces: the guard is what makes prediction usable.
// The band limit's reason, shown on the loop without the passivity layer (which would hide it).
TEST(SimulatedPair, UnlimitedCubicExtrapolationDestabilisesTheLoop) {
  const std::string netem = "delay 50ms 10ms distribution normal loss random 2%";
  const std::vector<ConfigOverride> ov{{"emulator.netem", netem}, {"predictor.method", "kf4"},
                                       {"predictor.bandwidth_hz", "0"}, {"controller.passivity", "off"},
                                       {"servo.estimator", "kf4"}};
  const HrtcConfig mc = load_config(kConfigs / "mentor.yaml", ov);
  const HrtcConfig tc = load_config(kConfigs / "trainee.yaml", ov);
  SimulatedPairOptions o;
  o.duration_s = 5.0;
  const SimulatedPairResult r = run_simulated_pair(mc, tc, o);
  report("kf4 unlimited", r);
  EXPECT_GT(r.trainee.clamped, 1000u);
  EXPECT_LE(r.trainee.max_force_n, r.trainee.force_limit_n);  // clamped, never beyond
  // The books show the loop creating energy: the network put out more than came in.
  const EnergyBooks& m = r.mentor.report.energy;
  const EnergyBooks& t = r.trainee.report.energy;
  EXPECT_LT(m.observer_min_mj, -10.0);
  EXPECT_GT(m.out_mj.sum() + t.out_mj.sum(), m.in_mj.sum() + t.in_mj.sum());
}

// The case: 150 ms one way, adaptive prediction, no jitter or loss. Without the
// passivity layer the trainee's force sits on the clamp; with it, it never does, and the books
// balance (each site counts no more of the other's input than the other booked).
TEST(SimulatedPair, PassivityTakesTheLoopAt150msOffTheClamp) {
  // The sender's estimator pinned to the thesis' filter, the loop the issue measured: with the
  // IMM (the default since) the loop without the layer stays off the clamp at 150 ms.
  const std::vector<ConfigOverride> base{
      {"emulator.netem", "delay 150ms"}, {"predictor.method", "adaptive"}, {"servo.estimator", "kf4"}};
  SimulatedPairOptions o;
  o.duration_s = 20.0;  // the loop without it takes ~10 s to build up to the clamp
  auto run = [&](const char* mode) {
    std::vector<ConfigOverride> ov = base;
    ov.push_back({"controller.passivity", mode});
    return run_simulated_pair(load_config(kConfigs / "mentor.yaml", ov), load_config(kConfigs / "trainee.yaml", ov), o);
  };
  const SimulatedPairResult off = run("off");
  const SimulatedPairResult on = run("tdpa");
  report("150ms off", off);
  report("150ms tdpa", on);
  EXPECT_GT(off.trainee.clamped + off.mentor.clamped, 0u);
  EXPECT_LT(off.mentor.report.energy.observer_min_mj, -10.0);  // the channel created energy
  EXPECT_EQ(on.trainee.clamped + on.mentor.clamped, 0u);
  for (const SimulatedSiteResult* s : {&on.mentor, &on.trainee}) {
    EXPECT_GE(s->report.energy.observer_min_mj, -1.0) << s->report.name;
    EXPECT_GT(s->report.energy.dissipated_mj.sum(), 0.0) << s->report.name;
    EXPECT_GT(s->report.energy.remote_samples, 0u) << s->report.name;
    EXPECT_EQ(s->report.energy.unguarded_ticks, 0u) << s->report.name;
  }
  EXPECT_LE(on.trainee.report.energy.remote_in_mj.sum(), on.mentor.report.energy.in_mj.sum());
  EXPECT_LE(on.mentor.report.energy.remote_in_mj.sum(), on.trainee.report.energy.in_mj.sum());
  EXPECT_GT(on.trainee.report.energy.remote_in_mj.sum(), 0.5 * on.mentor.report.energy.in_mj.sum());
}

// Delays past 100 ms: the link must come up and stay up at any one-way delay the clock sync
// covers (its max_rtt, 2 s); at 400 ms and beyond it never did (the sync forgot its
// requests before their replies came back). Stability at such delays is TDPA's job
// (passivity-grid); here: up, synchronised, and the delay measured as configured.
TEST(SimulatedPair, TheLinkComesUpAtLongDelays) {
  for (int one_way_ms : {350, 500, 800}) {
    const std::string netem = "delay " + std::to_string(one_way_ms) + "ms 5ms distribution normal";
    const double duration_s = 10.0;
    const SimulatedPairResult r = session("none", netem, duration_s);
    report(netem.c_str(), r);
    // Coming up takes a hello and clock-sync exchanges, each a round trip: at most two
    // round trips and half a second down, and up for good after that.
    const double rtt_s = 2e-3 * one_way_ms;
    const double min_up = 1.0 - (2.0 * rtt_s + 0.5) / duration_s;
    EXPECT_GT(r.mentor.up_fraction, min_up) << netem;
    EXPECT_GT(r.trainee.up_fraction, min_up) << netem;
    for (const auto* site : {&r.mentor, &r.trainee}) {
      EXPECT_GT(site->max_delay_ms, one_way_ms) << netem;
      EXPECT_LT(site->max_delay_ms, one_way_ms + 60) << netem;
    }
    EXPECT_EQ(r.mentor.clamped + r.trainee.clamped, 0u) << netem;
  }
}

TEST(SimulatedPair, IsDeterministic) {
  const std::string netem = "delay 30ms 5ms loss random 5%";
  const SimulatedPairResult a = session("adaptive", netem, 3.0);
  const SimulatedPairResult b = session("adaptive", netem, 3.0);
  EXPECT_EQ(a.tracking_rmse_mm, b.tracking_rmse_mm);
  EXPECT_EQ(a.trainee.link.lost, b.trainee.link.lost);
  EXPECT_GT(a.trainee.link.lost, 0u);
}

// A trainee whose playout of the mentor starves (here: 70 % of the mentor's datagrams lost on
// the way, as a flood at the trainee's socket does) conceals most frames, so its own force
// ramps down and it drifts. It says so in its samples, and the mentor, which loses nothing,
// eases off instead of pulling its hand towards a trainee that is not following.
TEST(SimulatedPair, AStarvingTraineeDoesNotDragTheMentor) {
  const auto run = [](const char* gain) {
    std::vector<ConfigOverride> m = overrides("delay 5ms loss random 70%", "adaptive");
    m.push_back({"controller.peer_starving_gain", gain});
    const HrtcConfig mc = load_config(kConfigs / "mentor.yaml", m);
    const HrtcConfig tc = load_config(kConfigs / "trainee.yaml", overrides("delay 5ms", "adaptive"));
    SimulatedPairOptions o;
    o.duration_s = 6.0;
    o.skip_s = 2.0;
    return run_simulated_pair(mc, tc, o);
  };
  const SimulatedPairResult eased = run("0");
  const SimulatedPairResult not_eased = run("1");  // the peer's word ignored: the old behaviour
  report("eased", eased);
  report("not eased", not_eased);
  EXPECT_GT(eased.mentor.up_fraction, 0.99);
  EXPECT_GT(eased.mentor.report.peer_starving_ticks, 0.8 * static_cast<double>(eased.scored_ticks));
  EXPECT_EQ(eased.mentor.clamped, 0u);
  EXPECT_LT(eased.mentor.rms_force_n, 0.25 * not_eased.mentor.rms_force_n);
  // Without easing the same run holds the mentor at its force limit (the symptom):
  // the scenario is the one the easing is for.
  EXPECT_GT(not_eased.mentor.clamped, 100u);
}

TEST(SimulatedPair, RejectsMismatchedRoles) {
  const HrtcConfig mc = load_config(kConfigs / "mentor.yaml");
  EXPECT_THROW((void)run_simulated_pair(mc, mc), telementor::InvalidArgument);
}

}  // namespace
