// telementor rt-check: can this host hold the servo rate at all? Runs the host baseline
// alone (hrtc/host_baseline.hpp: a bare thread sleeping to absolute 1 kHz deadlines at
// SCHED_FIFO, doing nothing) and says in one line whether its period's p99.9 stays under
// 1.5 periods, and if not why (no SCHED_FIFO, a hypervisor stall, cgroup throttling, load).
// The same baseline runs beside every hrtc's servo; this is it without the servo.
//
//   telementor rt-check                      # 10 s at SCHED_FIFO 80
//   telementor rt-check --duration 30s --priority 40 --cpu 1 --json
#include <nlohmann/json.hpp>

#include <chrono>
#include <iostream>
#include <memory>
#include <optional>
#include <thread>

#include "command.hpp"
#include "flags.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/hrtc/host_baseline.hpp"
#include "telementor/hrtc/report.hpp"

namespace telementor::cli {
namespace {

struct Options {
  std::string duration = "10s", period = "1ms";
  int priority = 80;
  int cpu = -1;
  bool json = false;
  bool require = false;
};

int run(const Options& o) {
  const core::Nanos duration = duration_flag("--duration", o.duration);
  const core::Nanos period = duration_flag("--period", o.period);
  if (duration < period * 100) throw UsageError("--duration: at least 100 periods (" + o.period + " each)");
  if (o.priority < 1 || o.priority > 99) throw UsageError("--priority: expected 1..99");
  if (o.cpu < -1) throw UsageError("--cpu: expected -1 (none) or a CPU number");
  hrtc::HostBaseline baseline({.period = period, .realtime = true, .priority = o.priority, .cpu = o.cpu, .window = {}});
  const hrtc::HostCounters before = hrtc::read_host_counters();
  const auto t0 = std::chrono::steady_clock::now();
  baseline.start(hrtc::monotonic_now());
  std::this_thread::sleep_for(duration);
  baseline.stop();
  const double ran_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const hrtc::HostCounters after = hrtc::read_host_counters();
  const core::DurationSummary p = baseline.timing().period().summary();
  const core::RealtimeResult& rt = baseline.realtime_result();
  const hrtc::HostVerdict v = hrtc::judge_host(p, period, rt, before, after, ran_s);
  if (o.json) {
    nlohmann::ordered_json j = {{"holds_rate", v.holds},
                                {"verdict", v.line},
                                {"reasons", v.reasons},
                                {"rate_hz", 1e9 / static_cast<double>(period.count())},
                                {"duration_s", ran_s},
                                {"realtime", rt.granted() ? rt.granted_text() : "refused " + rt.refused_text()},
                                {"period_us", hrtc::latency_us(p)},
                                {"lateness_us", hrtc::latency_us(baseline.timing().lateness().summary())},
                                {"missed", baseline.timing().missed()}};
    if (before.have_steal && after.have_steal) j["steal_s"] = after.steal_s - before.steal_s;
    if (before.have_throttle && after.have_throttle) j["throttled_periods"] = after.throttled_periods - before.throttled_periods;
    j["hypervisor"] = after.hypervisor;
    std::cout << j.dump() << "\n";
  } else {
    std::cout << v.line << "\n";
  }
  return o.require && !v.holds ? 1 : 0;
}

const bool registered = register_command(
    {"rt-check", "run the host baseline alone: can this host hold 1 kHz (p99.9 under 1.5 ms), and if not why",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--duration", o->duration, "how long to measure (e.g. 10s)");
       sub.add_option("--period", o->period, "the servo period (e.g. 1ms for 1 kHz)");
       sub.add_option("--priority", o->priority, "SCHED_FIFO priority 1..99 (the servo's: servo.priority)");
       sub.add_option("--cpu", o->cpu, "pin to this CPU (the servo's servo.cpu; -1 = none)");
       sub.add_flag("--json", o->json, "print one JSON object instead of the line");
       sub.add_flag("--require", o->require, "exit 1 when the host cannot hold the rate");
       sub.footer("Example:\n  telementor rt-check --duration 10s --priority 80\n"
                  "The same baseline runs beside every hrtc servo (stats servo.host_baseline_us); docs/realtime.md.\n"
                  "Exit codes: 0 measured (and with --require: the host holds the rate), 1 it cannot (--require) or a "
                  "run-time failure, 2 bad usage.");
       return [o] { return run(*o); };
     }});

}  // namespace
}  // namespace telementor::cli
