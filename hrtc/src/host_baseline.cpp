#include "telementor/hrtc/host_baseline.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "telementor/error.hpp"

namespace telementor::hrtc {

namespace {

std::string read_text(const char* path) {
  std::ifstream in(path);
  if (!in) return {};
  std::ostringstream o;
  o << in.rdbuf();
  return o.str();
}

// The unsigned number after `key ` at the start of a line of `text`.
bool keyed_value(std::string_view text, std::string_view key, std::uint64_t& value) {
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find('\n', at), text.size());
    const std::string_view line = text.substr(at, end - at);
    if (line.size() > key.size() && line.substr(0, key.size()) == key && line[key.size()] == ' ') {
      const std::string_view v = line.substr(key.size() + 1);
      return std::from_chars(v.data(), v.data() + v.size(), value).ec == std::errc{};
    }
    at = end + 1;
  }
  return false;
}

std::string us_text(core::Nanos d) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f", core::to_us(d));
  return b;
}

std::string fixed1(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

}  // namespace

HostBaseline::HostBaseline(HostBaselineConfig config) : config_(config), timing_(std::make_unique<ServoTiming>()) {
  if (config_.period <= core::Nanos{0}) throw InvalidArgument("host baseline: period must be > 0");
  if (config_.window < core::Nanos{0}) throw InvalidArgument("host baseline: window must be >= 0");
  if (config_.priority < 1 || config_.priority > 99)
    throw InvalidArgument("host baseline: SCHED_FIFO priority must be 1..99");
}

HostBaseline::~HostBaseline() { stop(); }

void HostBaseline::start(core::Nanos epoch) {
  if (thread_.joinable()) throw StateError("host baseline: already started");
  epoch_ = epoch;
  stop_.store(false);
  go_.store(false);
  thread_ = std::thread([this] {
    while (!go_.load(std::memory_order_acquire)) std::this_thread::yield();
    run();
  });
  // The servo's own settings, but not mlockall: that is process-wide and the servo's call.
  rt_ = core::apply_realtime(
      thread_, {.priority = config_.realtime ? config_.priority : 0, .cpu = config_.cpu, .lock_memory = false});
  go_.store(true, std::memory_order_release);
}

void HostBaseline::stop() noexcept {
  stop_.store(true, std::memory_order_release);
  go_.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
}

void HostBaseline::run() noexcept {
  const core::Nanos period = config_.period, window = config_.window;
  // Deadlines on the epoch's grid, as the servo's are on its own.
  core::Nanos deadline = epoch_ + period;
  const core::Nanos now0 = monotonic_now();
  if (deadline <= now0) deadline += period * static_cast<std::int64_t>((now0 - deadline) / period + 1);
  while (!stop_.load(std::memory_order_acquire)) {
    if (!baseline_window_on(deadline, epoch_, window)) {
      // Off: no wake-ups but a few stop checks; the first period of the next window is not one.
      const core::Nanos on = epoch_ + window * (((deadline - epoch_) / window) + 1);
      while (!stop_.load(std::memory_order_acquire) && monotonic_now() < on - period)
        sleep_until_monotonic(std::min(on - period, monotonic_now() + std::chrono::milliseconds(20)));
      deadline = on;
      timing_->restart();
      continue;
    }
    sleep_until_monotonic(deadline);
    const core::Nanos wake = monotonic_now();
    timing_->record(deadline, wake, wake, period);
    std::uint64_t missed = 0;
    deadline = next_deadline(deadline, monotonic_now(), period, missed);
    timing_->add_missed(missed);
  }
}

bool parse_proc_stat_steal(std::string_view text, double ticks_per_s, double& steal_s) {
  if (text.substr(0, 4) != "cpu " || ticks_per_s <= 0.0) return false;
  std::istringstream in(std::string(text.substr(4, text.find('\n') - 4)));
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    if (!(in >> v)) return false;
  steal_s = static_cast<double>(v) / ticks_per_s;
  return true;
}

bool parse_cgroup_throttling(std::string_view text, std::uint64_t& periods, double& seconds) {
  if (!keyed_value(text, "nr_throttled", periods)) return false;
  std::uint64_t t = 0;
  if (keyed_value(text, "throttled_usec", t)) seconds = static_cast<double>(t) * 1e-6;
  else if (keyed_value(text, "throttled_time", t)) seconds = static_cast<double>(t) * 1e-9;
  else return false;
  return true;
}

HostCounters read_host_counters() {
  HostCounters c;
  c.have_steal = parse_proc_stat_steal(read_text("/proc/stat"), static_cast<double>(::sysconf(_SC_CLK_TCK)), c.steal_s);
  for (const char* path : {"/sys/fs/cgroup/cpu.stat", "/sys/fs/cgroup/cpu/cpu.stat", "/sys/fs/cgroup/cpu,cpuacct/cpu.stat"}) {
    if (parse_cgroup_throttling(read_text(path), c.throttled_periods, c.throttled_s)) {
      c.have_throttle = true;
      break;
    }
  }
  const std::string info = read_text("/proc/cpuinfo");
  c.hypervisor = info.find(" hypervisor") != std::string::npos;
  double load = -1.0;
  if (std::sscanf(read_text("/proc/loadavg").c_str(), "%lf", &load) == 1) c.load_1min = load;
  return c;
}

HostVerdict judge_host(const core::DurationSummary& period, core::Nanos nominal, const core::RealtimeResult& realtime,
                       const HostCounters& before, const HostCounters& after, double run_s) {
  HostVerdict v;
  const double rate_hz = nominal > core::Nanos{0} ? 1e9 / static_cast<double>(nominal.count()) : 0.0;
  const core::Nanos bound = nominal + nominal / 2;
  const bool measured = period.count >= 100;
  v.holds = measured && period.p999 < bound;
  std::string figures = "bare-loop period p99 " + us_text(period.p99) + " us, p99.9 " + us_text(period.p999) + " us, max " +
                        us_text(period.max) + " us over " + std::to_string(period.count) + " periods" +
                        (after.load_1min >= 0.0 ? ", load average " + fixed1(after.load_1min) : std::string());
  if (!measured) v.reasons.push_back("too few periods measured (" + std::to_string(period.count) + " < 100)");
  if (!v.holds) {
    if (!realtime.sched_fifo.requested) v.reasons.push_back("no SCHED_FIFO (not requested: servo.realtime false)");
    else if (realtime.sched_fifo.refused())
      v.reasons.push_back("no SCHED_FIFO (" + realtime.sched_fifo.error.message() +
                          "; needs CAP_SYS_NICE or an rtprio limit, see ulimit -r)");
    if (before.have_steal && after.have_steal && after.steal_s > before.steal_s && run_s > 0.0)
      v.reasons.push_back("a hypervisor stall: " + fixed1((after.steal_s - before.steal_s) * 1e3) +
                          " ms of steal time during the run (" +
                          fixed1(100.0 * (after.steal_s - before.steal_s) / run_s) + "% of one CPU)");
    else if (after.hypervisor && period.max > 2 * nominal)
      v.reasons.push_back("a hypervisor stall (a virtual machine, no steal time accounted during the run; longest gap " +
                          us_text(period.max) + " us)");
    if (before.have_throttle && after.have_throttle && after.throttled_periods > before.throttled_periods)
      v.reasons.push_back("throttling: the cgroup's CPU quota throttled it " +
                          std::to_string(after.throttled_periods - before.throttled_periods) + " times (" +
                          fixed1((after.throttled_s - before.throttled_s) * 1e3) + " ms)");
    if (v.reasons.empty())
      v.reasons.push_back("no steal time, no throttling: other load on the machine (load average " +
                          (after.load_1min >= 0.0 ? fixed1(after.load_1min) : std::string("unknown")) + ")");
  }
  const std::string rate = fixed1(rate_hz).substr(0, fixed1(rate_hz).size() - 2);  // "1000"
  if (v.holds) {
    v.line = "host holds " + rate + " Hz: " + figures + " (p99.9 under " + us_text(bound) + " us)";
  } else {
    v.line = "host cannot hold " + rate + " Hz: " + figures + " (p99.9 not under " + us_text(bound) + " us); why: ";
    for (std::size_t i = 0; i < v.reasons.size(); ++i) v.line.append(i == 0 ? "" : "; ").append(v.reasons[i]);
  }
  return v;
}

}  // namespace telementor::hrtc
