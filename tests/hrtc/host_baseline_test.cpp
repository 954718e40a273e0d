// The host baseline: its windows, the servo's split by them (simulated time), the readers
// of the host's counters, the verdict, and the thread's start/stop (not timed).
#include "telementor/hrtc/host_baseline.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "telementor/error.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/report.hpp"

using namespace telementor;
using namespace telementor::hrtc;
using std::chrono::microseconds;
using std::chrono::milliseconds;

namespace {

core::DurationSummary period_of(microseconds p99, microseconds p999, microseconds max, std::uint64_t n = 10000) {
  core::DurationSummary s;
  s.count = n;
  s.p50 = microseconds(1000);
  s.p99 = p99;
  s.p999 = p999;
  s.max = max;
  return s;
}

core::RealtimeResult fifo_granted() {
  core::RealtimeResult r;
  r.request.priority = 80;
  r.sched_fifo = {.requested = true, .granted = true, .error = {}};
  return r;
}

TEST(HostBaseline, WindowsAlternateFromTheEpochOnFirst) {
  const core::Nanos epoch = milliseconds(100), w = milliseconds(10);
  EXPECT_TRUE(baseline_window_on(epoch, epoch, w));
  EXPECT_TRUE(baseline_window_on(epoch + milliseconds(9), epoch, w));
  EXPECT_FALSE(baseline_window_on(epoch + milliseconds(10), epoch, w));
  EXPECT_FALSE(baseline_window_on(epoch + milliseconds(19), epoch, w));
  EXPECT_TRUE(baseline_window_on(epoch + milliseconds(20), epoch, w));
  EXPECT_FALSE(baseline_window_on(epoch - milliseconds(1), epoch, w));
  EXPECT_TRUE(baseline_window_on(core::Nanos{0}, epoch, core::Nanos{0}));  // no window: always on
}

// The servo's periods sorted by the windows in simulated time: every period lands in one of
// the two, in proportion to the windows, and a slow "on" phase shows only there.
TEST(HostBaseline, ServoTimingSplitsItsPeriodsByTheWindows) {
  ServoTiming t;
  t.split_by_baseline(core::Nanos{0}, milliseconds(50));
  const core::Nanos period = milliseconds(1);
  core::Nanos deadline{0};
  for (int i = 0; i < 1000; ++i) {
    // 30 µs late in the on windows, on time in the off ones.
    const core::Nanos wake = deadline + (baseline_window_on(deadline, core::Nanos{0}, milliseconds(50)) ? microseconds(30) : core::Nanos{0});
    t.record(deadline, wake, wake + microseconds(5), period);
    deadline += period;
  }
  EXPECT_EQ(t.period().count(), 999u);
  EXPECT_EQ(t.period_baseline_on().count() + t.period_baseline_off().count(), t.period().count());
  EXPECT_NEAR(static_cast<double>(t.period_baseline_on().count()), 500.0, 2.0);
  // Each window's first period carries the step; inside a window periods are 1 ms (to the
  // histogram's 1/128).
  EXPECT_NEAR(core::to_us(t.period_baseline_off().quantile(0.5)), 1000.0, 8.0);
  EXPECT_NEAR(core::to_us(t.period_baseline_on().quantile(0.5)), 1000.0, 8.0);
  EXPECT_GT(t.period_baseline_on().max(), period);
  EXPECT_LT(t.period_baseline_off().min(), period);

  ServoTiming unsplit;
  unsplit.record(core::Nanos{0}, core::Nanos{0}, core::Nanos{0}, period);
  unsplit.record(period, period, period, period);
  EXPECT_EQ(unsplit.period().count(), 1u);
  EXPECT_EQ(unsplit.period_baseline_on().count() + unsplit.period_baseline_off().count(), 0u);
}

TEST(HostBaseline, RestartForgetsTheLastWake) {
  ServoTiming t;
  t.record(core::Nanos{0}, core::Nanos{0}, core::Nanos{0}, milliseconds(1));
  t.restart();
  t.record(milliseconds(600), milliseconds(600), milliseconds(600), milliseconds(1));
  EXPECT_EQ(t.period().count(), 0u);  // the 600 ms pause is no period
  EXPECT_EQ(t.ticks(), 2u);
}

TEST(HostCounters, ParsesStealAndCgroupThrottling) {
  double steal = 0.0;
  ASSERT_TRUE(parse_proc_stat_steal("cpu  3720047 31331 863471 838339 5384 0 20616 250 0 0\ncpu0 1 2 3\n", 100.0, steal));
  EXPECT_DOUBLE_EQ(steal, 2.5);
  EXPECT_FALSE(parse_proc_stat_steal("cpu0 1 2 3 4 5 6 7 8\n", 100.0, steal));
  EXPECT_FALSE(parse_proc_stat_steal("cpu  1 2 3\n", 100.0, steal));
  std::uint64_t n = 0;
  double s = 0.0;
  ASSERT_TRUE(parse_cgroup_throttling("usage_usec 5\nnr_periods 10\nnr_throttled 3\nthrottled_usec 1500\n", n, s));
  EXPECT_EQ(n, 3u);
  EXPECT_DOUBLE_EQ(s, 0.0015);
  ASSERT_TRUE(parse_cgroup_throttling("nr_periods 0\nnr_throttled 7\nthrottled_time 2000000\n", n, s));  // cgroup v1, ns
  EXPECT_EQ(n, 7u);
  EXPECT_DOUBLE_EQ(s, 0.002);
  EXPECT_FALSE(parse_cgroup_throttling("", n, s));
  EXPECT_FALSE(parse_cgroup_throttling("nr_throttled_x 4\n", n, s));
}

TEST(HostVerdict, HoldsUnderOneAndAHalfPeriods) {
  const HostVerdict v = judge_host(period_of(microseconds(1100), microseconds(1400), microseconds(2000)), milliseconds(1),
                                   fifo_granted(), {}, {}, 10.0);
  EXPECT_TRUE(v.holds);
  EXPECT_TRUE(v.reasons.empty());
  EXPECT_EQ(v.line.rfind("host holds 1000 Hz: bare-loop period p99 1100 us, p99.9 1400 us", 0), 0u) << v.line;
}

TEST(HostVerdict, SaysWhyNot) {
  const core::DurationSummary bad = period_of(microseconds(1150), microseconds(2700), microseconds(9000));
  // A refused SCHED_FIFO, with the OS's reason.
  core::RealtimeResult refused = fifo_granted();
  refused.sched_fifo = {.requested = true, .granted = false, .error = std::make_error_code(std::errc::operation_not_permitted)};
  HostVerdict v = judge_host(bad, milliseconds(1), refused, {}, {}, 10.0);
  EXPECT_FALSE(v.holds);
  ASSERT_EQ(v.reasons.size(), 1u);
  EXPECT_NE(v.reasons[0].find("no SCHED_FIFO"), std::string::npos);
  EXPECT_NE(v.line.find("host cannot hold 1000 Hz"), std::string::npos);
  EXPECT_NE(v.line.find("p99.9 2700 us"), std::string::npos);

  // Steal time and cgroup throttling during the run, each named.
  HostCounters before, after;
  before.have_steal = after.have_steal = true;
  before.steal_s = 1.0;
  after.steal_s = 1.05;
  before.have_throttle = after.have_throttle = true;
  before.throttled_periods = 4;
  after.throttled_periods = 6;
  after.throttled_s = 0.012;
  v = judge_host(bad, milliseconds(1), fifo_granted(), before, after, 10.0);
  ASSERT_EQ(v.reasons.size(), 2u) << v.line;
  EXPECT_NE(v.reasons[0].find("hypervisor stall: 50.0 ms of steal"), std::string::npos) << v.reasons[0];
  EXPECT_NE(v.reasons[1].find("throttled it 2 times (12.0 ms)"), std::string::npos) << v.reasons[1];

  // A VM without steal accounting, with long gaps.
  HostCounters vm;
  vm.hypervisor = true;
  v = judge_host(bad, milliseconds(1), fifo_granted(), vm, vm, 10.0);
  ASSERT_EQ(v.reasons.size(), 1u);
  EXPECT_NE(v.reasons[0].find("virtual machine"), std::string::npos);

  // Nothing to blame: the load.
  HostCounters loaded;
  loaded.load_1min = 3.5;
  v = judge_host(bad, milliseconds(1), fifo_granted(), loaded, loaded, 10.0);
  ASSERT_EQ(v.reasons.size(), 1u);
  EXPECT_NE(v.reasons[0].find("load average 3.5"), std::string::npos);

  // Too short a run is no verdict.
  v = judge_host(period_of(microseconds(1000), microseconds(1000), microseconds(1000), 50), milliseconds(1), fifo_granted(),
                 {}, {}, 0.05);
  EXPECT_FALSE(v.holds);
  EXPECT_NE(v.line.find("too few periods"), std::string::npos);
}

// The thread itself: it ticks, stops promptly in an off window, and refuses bad settings.
// Not timed: at least one period in 50 ms of a 1 ms loop, however loaded the machine.
TEST(HostBaseline, ThreadRecordsPeriodsAndStops) {
  EXPECT_THROW(HostBaseline({.period = core::Nanos{0}}), InvalidArgument);
  EXPECT_THROW(HostBaseline({.period = milliseconds(1), .realtime = true, .priority = 0}), InvalidArgument);
  EXPECT_THROW(HostBaseline({.period = milliseconds(1), .realtime = true, .priority = 80, .cpu = -1, .window = milliseconds(-1)}),
               InvalidArgument);
  HostBaseline b({.period = milliseconds(1), .realtime = false, .priority = 80, .cpu = -1, .window = milliseconds(20)});
  b.start(monotonic_now());
  EXPECT_THROW(b.start(monotonic_now()), StateError);
  std::this_thread::sleep_for(milliseconds(50));
  b.stop();
  b.stop();
  EXPECT_GE(b.timing().ticks(), 1u);
  EXPECT_FALSE(b.realtime_result().sched_fifo.requested);
}

TEST(HostReportJson, CarriesTheBaselineTheExcessAndThePerturbation) {
  SiteReport r;
  r.name = "mentor";
  r.period = period_of(microseconds(1185), microseconds(1400), microseconds(3000));
  EXPECT_EQ(nlohmann::json::parse(to_json(r))["servo"].count("host_baseline_us"), 0u);  // none ran
  r.host.measured = true;
  r.host.period = period_of(microseconds(1146), microseconds(1380), microseconds(2500));
  r.host.servo_with = period_of(microseconds(1190), microseconds(1410), microseconds(3000));
  r.host.servo_without = period_of(microseconds(1180), microseconds(1390), microseconds(2800));
  r.host.holds = true;
  r.host.verdict = "host holds 1000 Hz: ...";
  const nlohmann::json j = nlohmann::json::parse(to_json(r));
  const nlohmann::json& s = j["servo"];
  EXPECT_DOUBLE_EQ(s["host_baseline_us"]["p99"].get<double>(), 1146.0);
  EXPECT_DOUBLE_EQ(s["host_baseline_us"]["p999"].get<double>(), 1380.0);
  EXPECT_DOUBLE_EQ(s["host_baseline_us"]["max"].get<double>(), 2500.0);
  // The servo in the baseline's windows (1190 / 1410) minus the baseline: the whole run's
  // period (1185 / 1400) includes the windows the baseline did not see.
  EXPECT_DOUBLE_EQ(s["period_us"]["excess_over_host"]["p99"].get<double>(), 44.0);
  EXPECT_DOUBLE_EQ(s["period_us"]["excess_over_host"]["p999"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(s["baseline_perturbation_us"]["with_minus_without_us"]["p99"].get<double>(), 10.0);
  EXPECT_EQ(s["host"]["holds_rate"], true);
  const std::string text = to_text(r);
  EXPECT_NE(text.find("servo excess over host (same windows): p99 44 us, p99.9 30"), std::string::npos) << text;
  EXPECT_NE(text.find("host holds 1000 Hz"), std::string::npos);
}

TEST(HostBaselineConfig, KeysAreReadAndChecked) {
  const HrtcConfig d = parse_config("", "empty.yaml");
  EXPECT_TRUE(d.servo.host_baseline);
  EXPECT_EQ(d.servo.host_baseline_window, milliseconds(500));
  const HrtcConfig c = parse_config("servo:\n  host_baseline: false\n  host_baseline_window_s: 2\n", "c.yaml");
  EXPECT_FALSE(c.servo.host_baseline);
  EXPECT_EQ(c.servo.host_baseline_window, std::chrono::seconds(2));
  EXPECT_THROW((void)parse_config("servo:\n  host_baseline_window_s: 0\n", "c.yaml"), ConfigError);
}

}  // namespace
