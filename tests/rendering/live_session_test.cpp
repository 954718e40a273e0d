// The live session's loop body in simulated time: the scheduled switch takes effect at its
// tick, the scripted hand taps Case I and Case II in turn and every tap reaches the ball, the
// force sent never exceeds the device's limit, a bad configuration names its field, and the
// session is deterministic on a seed.
#include <gtest/gtest.h>

#include <chrono>
#include <vector>

#include "telementor/error.hpp"
#include "telementor/rendering/live_session.hpp"

namespace telementor::rendering {
namespace {

using namespace std::chrono_literals;

std::vector<LiveSample> run(LiveSession& s, int ticks) {
  std::vector<LiveSample> out;
  for (int k = 0; k < ticks; ++k) out.push_back(s.tick(std::chrono::milliseconds(k)));
  return out;
}

LiveConfig base() {
  LiveConfig c;
  c.tap_period = 250ms;
  c.stiffness_n_m = 400.0;
  return c;
}

TEST(LiveSession, AScheduledSwitchTakesEffectAtItsTick) {
  LiveConfig c = base();
  c.switches = {{300ms, Method::direct}, {700ms, Method::variable_stiffness}, {700ms, Method::fixed_origin}};
  LiveSession s(c);
  const std::vector<LiveSample> log = run(s, 1000);
  for (const LiveSample& r : log) {
    const Method want = r.t < 300ms ? Method::none : r.t < 700ms ? Method::direct : Method::fixed_origin;
    ASSERT_EQ(r.method, want) << "tick " << r.tick;
  }
  EXPECT_EQ(s.counters().method_changes, 3u);
  s.set_method(Method::none);  // a command between ticks: the next tick has it
  EXPECT_EQ(s.tick(1000ms).method, Method::none);
}

TEST(LiveSession, TheHandTapsCaseOneAndCaseTwoInTurnAndEveryTapTouches) {
  LiveConfig c = base();
  c.switches = {{1s, Method::direct}};
  LiveSession s(c);
  const std::vector<LiveSample> log = run(s, 2000);
  const LiveCounters& n = s.counters();
  EXPECT_EQ(n.taps, 8u);  // at 125, 375, ..., 1875 ms
  EXPECT_EQ(n.taps_without_contact, 0u);
  EXPECT_EQ(n.taps_by_method[0][0] + n.taps_by_method[0][1], 4u);
  EXPECT_EQ(n.taps_by_method[1][0], 2u);
  EXPECT_EQ(n.taps_by_method[1][1], 2u);
  std::uint32_t last_tap = 0;
  for (const LiveSample& r : log) {
    if (r.contact) {
      ASSERT_NE(r.tap_case, 0) << "contact while the hand holds the stylus off the ball, tick " << r.tick;
      EXPECT_GT(r.depth_m, 0.0);
      EXPECT_GT(r.k_commanded_n_m, 0.0);
      EXPECT_LE(r.k_commanded_n_m, r.k_max_n_m + 1e-9);
    }
    if (r.tap_case != 0 && r.tap != last_tap) {
      EXPECT_EQ(r.tap_case, r.tap % 2 == 1 ? 1 : 2) << "tap " << r.tap;
      last_tap = r.tap;
    }
  }
  EXPECT_EQ(last_tap, 8u);
  // The contact force is felt: the holding point sees the tap.
  EXPECT_GT(n.peak_hp_force_n, 0.05);
  EXPECT_GT(n.contact_ticks, 8u * 20u);  // each tap presses 50 ms
  EXPECT_LT(n.contact_ticks, 8u * 80u);
}

TEST(LiveSession, TheForceSentNeverExceedsTheDeviceLimit) {
  LiveConfig c = base();
  c.study.device.limits.force_n = 0.3;
  c.stiffness_n_m = 600.0;
  c.study.population.velocity_lo_m_s = 0.3;  // hard taps
  c.study.population.velocity_hi_m_s = 0.45;
  LiveSession s(c);
  for (const LiveSample& r : run(s, 1500)) {
    ASSERT_LE(r.sent_force_n.norm(), 0.3) << "tick " << r.tick;  // not a hair over: the seam's clamp guards its rounding
    ASSERT_LE(r.sent_torque_nm.norm(), c.study.device.limits.torque_nm);
  }
  EXPECT_GT(s.counters().wrench_clamps, 0u);  // the limit was reached, so the bound was tested
  EXPECT_LE(s.counters().peak_sent_force_n, 0.3);
}

TEST(LiveSession, IsDeterministicOnASeedAndTheSeedMatters) {
  LiveConfig c = base();
  LiveSession a(c), b(c);
  const std::vector<LiveSample> la = run(a, 800), lb = run(b, 800);
  for (std::size_t i = 0; i < la.size(); ++i) ASSERT_EQ(la[i].hp_force_n, lb[i].hp_force_n) << i;
  c.study.seed = 2;
  LiveSession d(c);
  const std::vector<LiveSample> ld = run(d, 800);
  bool differs = false;
  for (std::size_t i = 0; i < la.size(); ++i) differs = differs || la[i].hp_force_n != ld[i].hp_force_n;
  EXPECT_TRUE(differs);
}

void expect_refused(const LiveConfig& c, const std::string& field) {
  try {
    LiveSession s(c);
    ADD_FAILURE() << "accepted; expected a refusal naming " << field;
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

TEST(LiveSession, ABadConfigurationNamesItsField) {
  LiveConfig c = base();
  c.holding_m = 0.2;  // off a 130 mm stylus
  expect_refused(c, "holding_m");
  c.holding_m = 0.11;  // on it, but no room for the Case I taps beyond
  expect_refused(c, "holding_m");
  c.holding_m = 0.02;  // no room for Case II
  expect_refused(c, "holding_m");
  c = base();
  c.stiffness_n_m = 1500.0;  // above k_max at the distal-stage centre
  expect_refused(c, "stiffness_n_m");
  c.stiffness_n_m = 0.0;
  expect_refused(c, "stiffness_n_m");
  c = base();
  c.tap_period = 100ms;
  expect_refused(c, "tap_period");
  c = base();
  c.press = 80ms;
  expect_refused(c, "press");
  c = base();
  c.switches = {{2s, Method::direct}, {1s, Method::none}};
  expect_refused(c, "switches");
  c = base();
  c.study.renderer.scene.stylus_length_m = 0.0;
  expect_refused(c, "stylus_length_m");
}

}  // namespace
}  // namespace telementor::rendering
