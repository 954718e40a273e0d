#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/simulated_pair.hpp"

#include <gtest/gtest.h>

#include <filesystem>

using namespace telementor;
using namespace telementor::hrtc;

namespace {

const std::filesystem::path kConfigs = std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "configs";

telementor::ConfigError error_of(const std::string& yaml) {
  try {
    (void)parse_config(yaml, "test.yaml", kConfigs);
  } catch (const telementor::ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError for:\n" << yaml;
  return telementor::ConfigError("", 0, 0, "", "");
}

TEST(Config, EmptyFileGivesTheDefaults) {
  const HrtcConfig c = parse_config("", "empty.yaml");
  EXPECT_EQ(c.role, core::Role::mentor);
  EXPECT_EQ(c.name, "mentor");
  EXPECT_EQ(c.servo.thread.period, std::chrono::milliseconds(1));
  EXPECT_DOUBLE_EQ(c.device.simulated.force_limit_n, 3.3);
  EXPECT_EQ(c.predictor.config.method, predictor::Method::adaptive);
}

TEST(Config, ShippedFilesLoadAndTheMentorFileStatesTheDefaults) {
  const HrtcConfig m = load_config(kConfigs / "mentor.yaml");
  const HrtcConfig d = parse_config("", "empty.yaml");
  EXPECT_EQ(m.role, core::Role::mentor);
  EXPECT_EQ(m.network.local, d.network.local);
  EXPECT_EQ(m.device.simulated.mass_kg, d.device.simulated.mass_kg);
  EXPECT_EQ(m.device.simulated.damping_kg_s, d.device.simulated.damping_kg_s);
  EXPECT_EQ(m.hand.impedance.stiffness_n_mm, d.hand.impedance.stiffness_n_mm);
  ASSERT_EQ(m.controller.schedule.rows().size(), d.controller.schedule.rows().size());
  for (std::size_t i = 0; i < d.controller.schedule.rows().size(); ++i) {
    EXPECT_EQ(m.controller.schedule.rows()[i].delay_ms, d.controller.schedule.rows()[i].delay_ms);
    EXPECT_EQ(m.controller.schedule.rows()[i].gains.kp_n_mm, d.controller.schedule.rows()[i].gains.kp_n_mm);
  }
  EXPECT_EQ(m.jitter_buffer.max_missing_steps, d.jitter_buffer.max_missing_steps);
  const HrtcConfig t = load_config(kConfigs / "trainee.yaml");
  EXPECT_EQ(t.role, core::Role::trainee);
  EXPECT_EQ(t.hand.mode, HandSection::Mode::passive);
  EXPECT_EQ(t.network.local, m.network.peer);
  EXPECT_EQ(t.network.peer, m.network.local);
}

TEST(Config, NetemProfilesLoad) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(kConfigs / "netem")) {
    if (e.path().extension() != ".yaml") continue;
    EXPECT_FALSE(load_netem_profile(e.path()).empty()) << e.path();
    ++n;
  }
  EXPECT_GE(n, 3);
  const HrtcConfig c = parse_config("emulator:\n  profile: wan-50ms\n", "p.yaml", kConfigs);
  EXPECT_EQ(c.emulator.resolved, "delay 50ms 10ms distribution normal loss random 2%");
}

TEST(ConfigErrors, UnknownKeyNamesFileLineAndKey) {
  const telementor::ConfigError e = error_of("role: mentor\nhand:\n  mode: passive\n  stifness_n_mm: 0.1\n");
  EXPECT_EQ(e.file(), "test.yaml");
  EXPECT_EQ(e.line(), 4);
  EXPECT_EQ(e.column(), 3);
  EXPECT_EQ(e.key(), "hand.stifness_n_mm");
  EXPECT_NE(std::string(e.what()).find("test.yaml:4:3: hand.stifness_n_mm: unknown key"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("stiffness_n_mm"), std::string::npos);  // lists what is known
  EXPECT_EQ(error_of("colour: blue\n").key(), "colour");
}

TEST(ConfigErrors, WrongTypes) {
  telementor::ConfigError e = error_of("servo:\n  rate_hz: fast\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_EQ(e.key(), "servo.rate_hz");
  EXPECT_NE(std::string(e.what()).find("expected a finite number"), std::string::npos);
  EXPECT_EQ(error_of("servo:\n  realtime: maybe\n").key(), "servo.realtime");
  EXPECT_EQ(error_of("servo:\n  priority: 1.5\n").key(), "servo.priority");
  EXPECT_EQ(error_of("device:\n  mass_kg: [1, 2]\n").key(), "device.mass_kg");
  EXPECT_EQ(error_of("device:\n  mass_kg: 1\n").key(), "device.mass_kg");
  EXPECT_EQ(error_of("hand: 3\n").key(), "hand");
  EXPECT_EQ(error_of("network:\n  local: [1]\n").key(), "network.local");
  EXPECT_EQ(error_of("servo:\n  rate_hz: .nan\n").key(), "servo.rate_hz");
}

TEST(ConfigErrors, AKeyGivenTwiceIsRefusedNamingBothLines) {
  // yaml-cpp alone would keep one of the two silently.
  telementor::ConfigError e = error_of("servo:\n  rate_hz: 1000\n  priority: 80\n  rate_hz: 500\n");
  EXPECT_EQ(e.key(), "servo.rate_hz");
  EXPECT_EQ(e.line(), 4);
  EXPECT_EQ(e.column(), 3);
  EXPECT_STREQ(e.what(), "test.yaml:4:3: servo.rate_hz: given twice, at lines 2 and 4");
  e = error_of("role: mentor\nname: a\nrole: trainee\n");
  EXPECT_EQ(e.key(), "role");
  EXPECT_NE(std::string(e.what()).find("at lines 1 and 3"), std::string::npos) << e.what();
  // A whole section twice, and a key twice inside a list's row.
  EXPECT_EQ(error_of("servo:\n  rate_hz: 1000\nhand:\n  mode: none\nservo:\n  priority: 3\n").key(), "servo");
  EXPECT_EQ(error_of("controller:\n  gain_schedule:\n    - {delay_ms: 0, kp_n_mm: 0.1, delay_ms: 5}\n").key(),
            "controller.gain_schedule[0].delay_ms");
  // In a --set value too, named by the --set.
  try {
    (void)parse_config("", "test.yaml", kConfigs, {{"hand", "{mode: none, mode: passive}"}});
    ADD_FAILURE() << "no error";
  } catch (const telementor::ConfigError& c) {
    EXPECT_NE(std::string(c.what()).find("--set hand={mode: none, mode: passive}"), std::string::npos) << c.what();
    EXPECT_NE(std::string(c.what()).find("mode: given twice"), std::string::npos) << c.what();
  }
  // The same key in two sections is two keys.
  EXPECT_NO_THROW((void)parse_config("servo:\n  rate_hz: 1000\nnetwork:\n  send_rate_hz: 1000\n", "ok.yaml"));
}

TEST(ConfigErrors, AListOfTheWrongLengthSaysWhatLengthWasExpected) {
  telementor::ConfigError e = error_of("device:\n  mass_kg: [0.2, 0.2]\n");
  EXPECT_EQ(e.key(), "device.mass_kg");
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(std::string(e.what()).find("expected a list of 3 numbers [x, y, z] kg, got a list of 2"), std::string::npos)
      << e.what();
  e = error_of("hand:\n  script: via_points\n  via_points_mm: [[0, 0, 0], [1, 2, 3, 4]]\n");
  EXPECT_EQ(e.key(), "hand.via_points_mm");
  EXPECT_NE(std::string(e.what()).find("expected a list of 3 numbers [x, y, z] mm, got a list of 4"), std::string::npos)
      << e.what();
}

TEST(ConfigErrors, OutOfRangeAndBadChoices) {
  EXPECT_EQ(error_of("servo:\n  rate_hz: 0\n").key(), "servo.rate_hz");
  EXPECT_EQ(error_of("servo:\n  rate_hz: -5\n").key(), "servo.rate_hz");
  EXPECT_EQ(error_of("servo:\n  priority: 100\n").key(), "servo.priority");
  EXPECT_EQ(error_of("device:\n  force_limit_n: 0\n").key(), "device.force_limit_n");
  EXPECT_EQ(error_of("device:\n  workspace_min_mm: [0, 0, 0]\n  workspace_max_mm: [10, 0, 10]\n").key(),
            "device.workspace_max_mm");
  const telementor::ConfigError m = error_of("predictor:\n  method: psychic\n");
  EXPECT_EQ(m.key(), "predictor.method");
  EXPECT_NE(std::string(m.what()).find("none, first-order, kf4, adaptive"), std::string::npos) << m.what();
  EXPECT_EQ(error_of("predictor:\n  gain: 1.5\n").key(), "predictor.gain");
  EXPECT_EQ(error_of("role: observer\n").key(), "role");
  EXPECT_EQ(error_of("network:\n  peer: localhost\n").key(), "network.peer");
  EXPECT_EQ(error_of("network:\n  peer: 10.0.0.300:5\n").key(), "network.peer");
  EXPECT_EQ(error_of("network:\n  send_rate_hz: 2000\n").key(), "network.send_rate_hz");
  EXPECT_EQ(error_of("hand:\n  text: QQ\n").key(), "hand.text");
  EXPECT_EQ(error_of("hand:\n  script: via_points\n").key(), "hand.via_points_mm");
  EXPECT_EQ(error_of("hand:\n  script: csv\n  csv: nowhere.csv\n").key(), "hand.csv");
  EXPECT_EQ(error_of("jitter_buffer:\n  percentile: 0\n").key(), "jitter_buffer.percentile");
  EXPECT_EQ(error_of("emulator:\n  profile: atlantis\n").key(), "emulator.profile");
  EXPECT_EQ(error_of("emulator:\n  profile: lan\n  netem: delay 1ms\n").key(), "emulator.profile");
}

TEST(ConfigErrors, Passivity) {
  const HrtcConfig c = parse_config(
      "controller:\n  passivity: off\n  damping_cap_n_s_mm: 0.05\n  observer_window_s: 0.5\n", "p.yaml");
  EXPECT_EQ(c.passivity.mode, PassivityMode::off);
  EXPECT_EQ(c.passivity.damping_cap_n_s_mm, 0.05);
  EXPECT_EQ(c.passivity.window, std::chrono::milliseconds(500));
  EXPECT_EQ(parse_config("", "e.yaml").passivity.mode, PassivityMode::tdpa);
  for (const char* bad : {"  damping_cap_n_s_mm: -0.01\n", "  damping_cap_n_s_mm: .nan\n",
                          "  damping_cap_n_s_mm: .inf\n", "  damping_cap_n_s_mm: 0\n"}) {
    const telementor::ConfigError e = error_of(std::string("controller:\n") + bad);
    EXPECT_EQ(e.key(), "controller.damping_cap_n_s_mm") << bad;
    EXPECT_EQ(e.line(), 2u) << bad;
  }
  EXPECT_EQ(error_of("controller:\n  observer_window_s: 0\n").key(), "controller.observer_window_s");
  EXPECT_EQ(error_of("controller:\n  observer_window_s: 0.0001\n").key(), "controller.observer_window_s");
  EXPECT_EQ(error_of("controller:\n  observer_window_delay_ms: -5\n").key(), "controller.observer_window_delay_ms");
  EXPECT_EQ(error_of("controller:\n  observer_window_delay_ms: .nan\n").key(), "controller.observer_window_delay_ms");
  EXPECT_EQ(parse_config("controller:\n  observer_window_delay_ms: 0\n", "p.yaml").passivity.window_delay, core::Nanos{0});
  EXPECT_EQ(error_of("controller:\n  passivity: maybe\n").key(), "controller.passivity");
  EXPECT_EQ(error_of("controller:\n  oscillation_threshold_n: -1\n").key(), "controller.oscillation_threshold_n");
  // Through --set as well.
  EXPECT_EQ(parse_config("", "e.yaml", {}, {{"controller.passivity", "off"}}).passivity.mode, PassivityMode::off);
}

TEST(Config, RealtimePolicyIsBestEffortUnlessEnforced) {
  EXPECT_EQ(parse_config("", "empty.yaml").servo.thread.realtime_policy, core::RealtimePolicy::best_effort);
  EXPECT_EQ(load_config(kConfigs / "mentor.yaml").servo.thread.realtime_policy, core::RealtimePolicy::best_effort);
  EXPECT_EQ(parse_config("servo:\n  realtime_policy: enforce\n", "e.yaml").servo.thread.realtime_policy,
            core::RealtimePolicy::enforce);
  const telementor::ConfigError e = error_of("servo:\n  realtime_policy: sometimes\n");
  EXPECT_EQ(e.key(), "servo.realtime_policy");
  EXPECT_NE(std::string(e.what()).find("expected one of best_effort, enforce, got 'sometimes'"), std::string::npos)
      << e.what();
}

TEST(Config, AutoSettingsAreReadAndValidated) {
  const HrtcConfig c = parse_config(
      "predictor:\n  method: auto\n  auto:\n    combination: softmin\n    forgetting_s: 3\n    settle_s: 0\n"
      "    blends: false\n",
      "ok.yaml");
  const predictor::AutoSelectConfig& a = c.predictor.config.auto_select;
  EXPECT_EQ(c.predictor.config.method, predictor::Method::auto_select);
  EXPECT_EQ(a.combination, predictor::Combination::softmin);
  EXPECT_EQ(a.forgetting_s, 3.0);
  EXPECT_EQ(a.settle_s, 0.0);
  EXPECT_FALSE(a.blends);
  EXPECT_EQ(a.crossfade_s, predictor::AutoSelectConfig{}.crossfade_s);  // untouched keys keep their defaults
  EXPECT_EQ(error_of("predictor:\n  auto:\n    forgetting_s: 0\n").key(), "predictor.auto.forgetting_s");
  EXPECT_EQ(error_of("predictor:\n  auto:\n    horizon_change_keep: 1.5\n").key(), "predictor.auto.horizon_change_keep");
  EXPECT_EQ(error_of("predictor:\n  auto:\n    combination: vote\n").key(), "predictor.auto.combination");
  EXPECT_EQ(error_of("predictor:\n  auto:\n    unseen_motion_ratio: -1\n").key(), "predictor.auto.unseen_motion_ratio");
  EXPECT_EQ(parse_config("predictor:\n  auto:\n    unseen_motion_ratio: 0\n", "ok.yaml")
                .predictor.config.auto_select.unseen_motion_ratio,
            0.0);
  EXPECT_EQ(error_of("predictor:\n  auto:\n    hold_gate_kf4_ratio: -1\n").key(), "predictor.auto.hold_gate_kf4_ratio");
  EXPECT_EQ(parse_config("predictor:\n  auto:\n    hold_gate_kf4_ratio: 0\n", "ok.yaml")
                .predictor.config.auto_select.hold_gate_kf4_ratio,
            0.0);
  EXPECT_EQ(error_of("predictor:\n  auto:\n    gate_trusts_skill: maybe\n").key(), "predictor.auto.gate_trusts_skill");
  EXPECT_EQ(error_of("predictor:\n  auto:\n    mixture_shrink_horizons: -1\n").key(),
            "predictor.auto.mixture_shrink_horizons");
  EXPECT_EQ(error_of("predictor:\n  auto:\n    initial: auto\n").key(), "predictor.auto.initial");
  EXPECT_EQ(parse_config("predictor:\n  auto:\n    initial: kf4\n", "ok.yaml").predictor.config.auto_initial,
            predictor::Method::kf4);
  const telementor::ConfigError e = error_of("predictor:\n  auto:\n    forget_s: 2\n");
  EXPECT_EQ(e.key(), "predictor.auto.forget_s");
  EXPECT_EQ(e.line(), 3);
  // The shipped configs spell out auto's defaults: they must be the struct's.
  const HrtcConfig shipped = load_config(kConfigs / "trainee.yaml", {});
  const predictor::AutoSelectConfig d;
  EXPECT_EQ(shipped.predictor.config.auto_select.forgetting_s, d.forgetting_s);
  EXPECT_EQ(shipped.predictor.config.auto_select.settle_s, d.settle_s);
  EXPECT_EQ(shipped.predictor.config.auto_select.high_order_after_horizons, d.high_order_after_horizons);
  EXPECT_EQ(shipped.predictor.config.auto_select.unseen_motion_ratio, d.unseen_motion_ratio);
  EXPECT_EQ(shipped.predictor.config.auto_select.hold_gate_kf4_ratio, d.hold_gate_kf4_ratio);
  EXPECT_EQ(shipped.predictor.config.auto_select.mixture_shrink_horizons, d.mixture_shrink_horizons);
  EXPECT_EQ(shipped.predictor.config.auto_select.gate_trusts_skill, d.gate_trusts_skill);
  EXPECT_EQ(shipped.predictor.config.auto_select.crossfade_s, d.crossfade_s);
  EXPECT_EQ(shipped.predictor.config.auto_select.gate_skips_crossfade, d.gate_skips_crossfade);
  EXPECT_EQ(shipped.predictor.config.auto_select.adaptive_ridge, d.adaptive_ridge);
  EXPECT_EQ(shipped.predictor.config.auto_select.combination, d.combination);
  EXPECT_EQ(shipped.predictor.config.auto_initial, predictor::RemotePredictorConfig{}.auto_initial);
  const HrtcConfig overridden = load_config(kConfigs / "trainee.yaml", {{"predictor.auto.forgetting_s", "4"}});
  EXPECT_EQ(overridden.predictor.config.auto_select.forgetting_s, 4.0);
  EXPECT_FALSE(parse_config("predictor:\n  auto:\n    gate_skips_crossfade: false\n", "ok.yaml")
                   .predictor.config.auto_select.gate_skips_crossfade);
  EXPECT_EQ(error_of("predictor:\n  auto:\n    gate_skips_crossfade: 2\n").key(), "predictor.auto.gate_skips_crossfade");
}

TEST(ConfigErrors, GainSchedule) {
  const telementor::ConfigError e = error_of(
      "controller:\n  gain_schedule:\n    - {delay_ms: 50, kp_n_mm: 0.1, kd_n_s_mm: 0}\n"
      "    - {delay_ms: 20, kp_n_mm: 0.1, kd_n_s_mm: 0}\n");
  EXPECT_EQ(e.line(), 4);
  EXPECT_EQ(e.key(), "controller.gain_schedule[1]");
  EXPECT_EQ(error_of("controller:\n  gain_schedule:\n    - {delay_ms: 0, kp_n_mm: -1}\n").key(),
            "controller.gain_schedule[0].kp_n_mm");
  EXPECT_EQ(error_of("controller:\n  gain_schedule:\n    - {delay_ms: 0, kp: 1}\n").key(),
            "controller.gain_schedule[0].kp");
  EXPECT_EQ(error_of("controller:\n  gain_schedule: []\n").key(), "controller.gain_schedule");
  const HrtcConfig c = parse_config(
      "controller:\n  gain_schedule:\n    - {delay_ms: 0, kp_n_mm: 0.3, kd_n_s_mm: 0.003}\n"
      "    - {delay_ms: 100, kp_n_mm: 0.1, kd_n_s_mm: 0.001}\n",
      "ok.yaml");
  EXPECT_NEAR(c.controller.schedule.at(50.0).kp_n_mm, 0.2, 1e-12);
}

TEST(Config, OverridesAreAppliedAndValidated) {
  const HrtcConfig c = load_config(kConfigs / "trainee.yaml",
                                   {{"network.peer", "127.0.0.1:5000"}, {"predictor.method", "kf4"},
                                    {"duration_s", "7.5"}, {"log.position_csv", "/tmp/x.csv"}});
  EXPECT_EQ(c.network.peer, "127.0.0.1:5000");
  EXPECT_EQ(c.predictor.config.method, predictor::Method::kf4);
  EXPECT_EQ(c.duration_s, 7.5);
  EXPECT_EQ(c.role, core::Role::trainee);
}

TEST(ConfigErrors, BadOverridesNameTheOverride) {
  try {
    (void)load_config(kConfigs / "mentor.yaml", {{"servo.rate_hz", "-1"}});
    FAIL();
  } catch (const telementor::ConfigError& e) {
    EXPECT_EQ(e.file(), "--set servo.rate_hz=-1");
    EXPECT_EQ(e.key(), "servo.rate_hz");
    EXPECT_EQ(e.line(), 0);
    EXPECT_NE(std::string(e.what()).find("must be in [1, 20000] Hz"), std::string::npos) << e.what();
  }
  try {
    (void)load_config(kConfigs / "mentor.yaml", {{"servo.colour", "blue"}});
    FAIL();
  } catch (const telementor::ConfigError& e) {
    EXPECT_EQ(e.key(), "servo.colour");
    EXPECT_EQ(e.file(), "--set servo.colour=blue");
  }
  EXPECT_THROW((void)load_config(kConfigs / "mentor.yaml", {{"role.x", "1"}}), telementor::ConfigError);
  EXPECT_THROW((void)load_config(kConfigs / "mentor.yaml", {{"new.section.key", "1"}}), telementor::ConfigError);
}

TEST(ConfigErrors, SyntaxAndMissingFile) {
  const telementor::ConfigError e = error_of("servo:\n  rate_hz: [1, 2\n");
  EXPECT_GT(e.line(), 0);
  EXPECT_NE(std::string(e.what()).find("not valid YAML"), std::string::npos);
  try {
    (void)load_config("/nonexistent/site.yaml");
    FAIL();
  } catch (const telementor::ConfigError& x) {
    EXPECT_EQ(x.file(), "/nonexistent/site.yaml");
    EXPECT_NE(std::string(x.what()).find("cannot open"), std::string::npos);
  }
}

}  // namespace

// Issue 19: rates too small for any clock are refused with file:line:key, and the playout
// ring follows the servo rate, so the whole documented range of servo.rate_hz starts.
TEST(ConfigErrors, TinyRatesAreRefusedWithFileLineAndKey) {
  const telementor::ConfigError e = error_of("network:\n  send_rate_hz: 1e-300\n");
  EXPECT_EQ(e.key(), "network.send_rate_hz");
  EXPECT_EQ(e.line(), 2u);
  EXPECT_NE(std::string(e.what()).find("test.yaml:2:"), std::string::npos) << e.what();
  EXPECT_EQ(error_of("servo:\n  rate_hz: 1e-300\n").key(), "servo.rate_hz");
  EXPECT_EQ(error_of("network:\n  ve_status_rate_hz: 1e-300\n").key(), "network.ve_status_rate_hz");
}

TEST(Config, JitterBufferCapacityFollowsTheServoRate) {
  for (const double rate : {1000.0, 5000.0, 10000.0, 20000.0}) {
    const std::string yaml = "servo:\n  rate_hz: " + std::to_string(rate) + "\nnetwork:\n  send_rate_hz: 1000\n";
    const auto c = telementor::hrtc::parse_config(yaml, "rate.yaml");
    auto lc = telementor::hrtc::haptic_link_config(c);
    lc.channel.jitter.sample_period = lc.channel.sample_period;
    EXPECT_NO_THROW(lc.channel.jitter.validate()) << rate << " Hz, capacity " << c.jitter_buffer.capacity;
    EXPECT_GE(c.jitter_buffer.capacity, 4096) << rate;  // never below what the file says
  }
}
