// hrtc: one telementoring site (mentor or trainee) — the servo thread driving the local
// stylus, the haptic channel to the peer site, clock sync and the position log — until
// SIGINT/SIGTERM (or --duration), then a clean stop: force ramped to zero, bye sent,
// stats printed (and written as JSON with --stats-json).
//
//   hrtc --config configs/mentor.yaml
//   hrtc --config configs/trainee.yaml --predictor kf4 --position-log /tmp/t.csv
//   hrtc --config configs/mentor.yaml --key-file site.key --ve-listen 127.0.0.1:7600
//     # VE station: ve_station --hrtc 127.0.0.1:7600 --role mentor --key-file site.key --domain N
//
// SIGUSR1 switches the receive-side predictor to the next method at run time
// (none → first-order → kf4 → adaptive → auto → none).
//
// The haptic link is authenticated (docs/security.md): give the session key with
// network.key_file or --key-file FILE (make one with `telementor keygen -o FILE`).
//
// Fault injection (tests and demonstrations only): --clock-step-at 3s --clock-step 1s makes
// this site's clock (servo, link, VE channel; not the position log) jump by 1 s, 3 s after
// start, as if its time line had been stepped (see stepped_clock.hpp).

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <thread>

#include "site_link.hpp"
#include "stepped_clock.hpp"
#include "ve_bridge.hpp"
#include "telementor/core/command_line.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/configs_dir.hpp"
#include "telementor/hrtc/host_baseline.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/hrtc/site.hpp"

using namespace telementor;
using namespace telementor::hrtc;

namespace {

// The command line as typed.
struct Flags {
  std::string config_path;
  std::vector<std::string> sets;
  std::string role, local, peer, predictor_name, netem, position_log, stats_json, script, text, ve_listen, ve_port_file;
  std::string duration, key_file, clock_step_at, clock_step;
  bool solo = false;
  CLI::Option* ve_listen_option = nullptr;  // given at all (--ve-listen "" means none)
};

void declare_flags(CLI::App& app, Flags& f) {
  app.add_option("-c,--config", f.config_path,
                 "site configuration (YAML), e.g. configs/mentor.yaml (a relative path not found here is looked up in the "
                 "shipped configs/)");
  app.add_option("--set", f.sets, "override a key: --set network.peer=127.0.0.1:47002 (repeatable)");
  app.add_option("--role", f.role, "mentor | trainee (role)");
  app.add_option("--local", f.local, "UDP bind address a.b.c.d:port (network.local)");
  app.add_option("--peer", f.peer, "peer address a.b.c.d:port (network.peer)");
  app.add_option("--predictor", f.predictor_name, predictor::method_names(" | ") + " (predictor.method)");
  app.add_option("--netem", f.netem, "egress impairment, tc-netem syntax (emulator.netem)");
  app.add_option("--duration", f.duration, "stop after this long, e.g. 30s or 2min (duration_s; 0s = until a signal)");
  app.add_option("--script", f.script, "letters | via_points | csv (hand.script)");
  app.add_option("--text", f.text, "letters to write (hand.text)");
  app.add_option("--position-log", f.position_log, "write t,x,y,z of the stylus here (log.position_csv)");
  app.add_option("--stats-json", f.stats_json, "write the end-of-run stats as JSON here (log.stats_json)");
  f.ve_listen_option = app.add_option(
      "--ve-listen", f.ve_listen, "TCP address for the VE station, a.b.c.d:port (network.ve_listen; port 0 = any; \"\" = none)");
  app.add_option("--ve-port-file", f.ve_port_file, "write the VE channel's actual TCP port here once it listens");
  app.add_flag("--solo", f.solo, "no peer: run the servo alone (guiding force stays zero)");
  app.add_option("--key-file", f.key_file, "session key file, mode 0600 (network.key_file; make one: telementor keygen -o FILE)");
  const char* faults = "Fault injection (testing only)";
  app.add_option("--clock-step-at", f.clock_step_at, "when to step this site's clock, after start (e.g. 3s)")->group(faults);
  app.add_option("--clock-step", f.clock_step, "by how much (e.g. 1s, -1s): servo, link and VE see it, the position log not")
      ->group(faults);
}

// A duration flag by the one rule (core/duration.hpp: a unit is required); UsageError if not.
core::Nanos duration_flag(const char* flag, const std::string& text, core::DurationRule rule = {}) {
  std::string why;
  const std::optional<core::Nanos> d = core::parse_duration(text, rule, &why);
  if (!d) throw UsageError(std::string(flag) + ": " + why);
  return *d;
}

// --clock-step-at / --clock-step: a step of 0 at 0 is none.
struct ClockStep {
  core::Nanos at{0}, by{0};
  [[nodiscard]] bool any() const noexcept { return by != core::Nanos{0}; }
};

ClockStep clock_step_of(const Flags& f) {
  if (f.clock_step.empty() != f.clock_step_at.empty()) throw UsageError("--clock-step and --clock-step-at go together");
  if (f.clock_step.empty()) return {};
  ClockStep step;
  step.at = duration_flag("--clock-step-at", f.clock_step_at);
  step.by = duration_flag("--clock-step", f.clock_step, {.allow_zero = true, .allow_negative = true});
  return step;
}

// A path as a YAML string scalar.
std::string yaml_quoted(const std::string& text) {
  std::string quoted = "\"";
  for (const char ch : text) {
    if (ch == '"' || ch == '\\') quoted += '\\';
    quoted += ch;
  }
  return quoted + "\"";
}

// Every flag that stands for a config key, as the --set it means (after the --sets given).
std::vector<ConfigOverride> overrides_of(const Flags& f) {
  const std::string duration_s =
      f.duration.empty() ? std::string() : std::to_string(core::to_seconds(duration_flag("--duration", f.duration)));
  std::vector<ConfigOverride> overrides = parse_overrides(f.sets);
  auto set = [&](const char* key, const std::string& v) {
    if (!v.empty()) overrides.push_back({key, v});
  };
  set("role", f.role);
  set("network.local", f.local);
  set("network.peer", f.peer);
  if (f.ve_listen_option->count() > 0) overrides.push_back({"network.ve_listen", f.ve_listen.empty() ? "\"\"" : f.ve_listen});
  set("predictor.method", f.predictor_name);
  if (!f.netem.empty()) overrides.push_back({"emulator.netem", "\"" + f.netem + "\""});
  set("hand.script", f.script);
  set("hand.text", f.text);
  set("log.position_csv", f.position_log);
  set("log.stats_json", f.stats_json);
  set("duration_s", duration_s);
  // Relative to where hrtc was started (unlike the key in a config, which is relative to it).
  if (!f.key_file.empty())
    overrides.push_back({"network.key_file", yaml_quoted(std::filesystem::absolute(f.key_file).lexically_normal().string())});
  return overrides;
}

// Without --config, the built-in defaults; relative paths in them (netem profiles) resolve
// in the shipped configs/ wherever hrtc runs from (configs_dir.hpp).
HrtcConfig site_config(const Flags& f, const std::vector<ConfigOverride>& overrides) {
  namespace fs = std::filesystem;
  const std::optional<fs::path> configs = find_configs_dir();
  if (!f.config_path.empty()) {
    // "configs/mentor.yaml" typed in another directory: the shipped one.
    fs::path path = f.config_path;
    std::error_code ec;
    if (!fs::exists(path, ec) && path.is_relative() && configs) {
      const fs::path inside = *path.begin() == "configs" ? path.lexically_relative("configs") : path;
      if (fs::exists(*configs / inside, ec)) path = *configs / inside;
    }
    return load_config(path, overrides);
  }
  return parse_config("", "<defaults>", configs ? *configs : std::filesystem::current_path() / "configs", overrides);
}

// Signals are taken synchronously by the main thread only: blocked before any thread exists.
sigset_t block_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGUSR1);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  return signals;
}

// What the servo thread asked of the OS and got, for the stats JSON ("realtime").
nlohmann::ordered_json realtime_json(const ServoThread& servo) {
  const core::RealtimeResult& r = servo.realtime_result();
  auto setting = [](const core::RealtimeSetting& s) {
    return nlohmann::ordered_json{{"requested", s.requested}, {"granted", s.granted}, {"error", s.error ? s.error.message() : ""}};
  };
  nlohmann::ordered_json j{{"policy", core::to_string(servo.config().realtime_policy)},
                           {"granted", r.granted()},
                           {"refused", r.refused_text()},
                           {"sched_fifo", setting(r.sched_fifo)},
                           {"affinity", setting(r.affinity)},
                           {"lock_memory", setting(r.lock_memory)}};
  j["sched_fifo"]["priority"] = r.request.priority;
  j["affinity"]["cpu"] = r.request.cpu;
  return j;
}

// The same in one line for the end-of-run text.
std::string realtime_text(const ServoThread& servo) {
  const core::RealtimeResult& r = servo.realtime_result();
  std::string line = "realtime_policy ";
  line.append(core::to_string(servo.config().realtime_policy)).append(": ");
  if (r.granted()) return line.append(r.granted_text().empty() ? "nothing requested" : "granted " + r.granted_text());
  line.append("refused ").append(r.refused_text());
  if (!r.granted_text().empty()) line.append("; granted ").append(r.granted_text());
  return line;
}

// Written whole and renamed, so a reader never sees half a number.
void write_port_file(const std::string& file, std::uint16_t port) {
  { std::ofstream(file + ".tmp") << port << "\n"; }
  std::filesystem::rename(file + ".tmp", file);
}

// One running site: its parts, built in the order they depend on each other (and destroyed
// in the reverse one), then started, monitored, stopped and reported on.
class SiteRun {
 public:
  SiteRun(const HrtcConfig& config, const Flags& flags, const ClockStep& step)
      : config_(config),
        flags_(flags),
        step_(step),
        clock_(host_clock_, step.at, step.by),  // without a step it adds nothing
        link_(make_site_link(config, clock_, flags.solo)),
        log_(config.log.position_csv.empty()
                 ? nullptr
                 : std::make_unique<PositionLog>(config.log.position_csv, config.log.every_n_ticks, host_clock_)),
        // The VE bridge sees every tick first and hands it on to the position log.
        ve_(config.network.ve_listen.empty() ? nullptr
                                             : std::make_unique<VeBridge>(VeBridgeSettings::from(config), *link_, clock_, log_.get())),
        site_(config, link_->remote_link(), ve_ ? static_cast<TickObserver*>(ve_.get()) : log_.get()),
        servo_(config.servo.thread),
        baseline_(config.servo.host_baseline ? std::make_unique<HostBaseline>(HostBaselineConfig{
                                                   .period = config.servo.thread.period,
                                                   .realtime = config.servo.thread.realtime,
                                                   .priority = config.servo.thread.priority,
                                                   .cpu = config.servo.thread.cpu,
                                                   .window = config.servo.host_baseline_window})
                                             : nullptr) {
    if (step_.any())
      std::cout << config_.name << ": fault injection: clock steps by " << core::to_seconds(step_.by) << " s at "
                << core::to_seconds(step_.at) << " s" << std::endl;
  }

  // The VE channel, then the servo, then the link. The servo first: taking SCHED_FIFO and
  // mlockall can stall the whole process for a while, and a link already talking would stamp
  // what arrives meanwhile late — a clock offset and a T_d^max off by the stall. Until the
  // link starts the servo sees it down and commands no force.
  void start() {
    if (ve_) {
      ve_->attach(site_.controller());
      ve_->start();
      // Pasteable: the VE station's own command line for this site.
      const std::string address = VeBridgeSettings::from(config_).bind_address + ":" + std::to_string(ve_->port());
      // The station proves it holds the VE token, or else the session key (ve_link's rule).
      const std::string& key = !config_.network.ve_token_file.empty() ? config_.network.ve_token_file
                                                                      : config_.network.key_file;
      std::cout << config_.name << ": VE station channel on " << address << "; connect its VE station with:\n  ve_station --hrtc "
                << address << " --role " << to_string(config_.role) << " --key-file " << key << " --domain N"
                << std::endl;
      if (!flags_.ve_port_file.empty()) write_port_file(flags_.ve_port_file, ve_->port());
    }
    t0_ = std::chrono::steady_clock::now();
    // The baseline's windows and the servo's split of its own periods share one epoch.
    const core::Nanos epoch = monotonic_now();
    if (baseline_) servo_.split_timing_by(epoch, baseline_->config().window);
    servo_.start(site_.loop(), clock_);  // under realtime_policy enforce a refusal throws here
    if (baseline_) {
      host_before_ = read_host_counters();
      baseline_->start(epoch);
    }
    link_->start();
    std::cout << config_.name << ": " << servo_.realtime_report() << "\n"
              << config_.name << ": " << to_string(config_.role) << " on " << config_.network.local << " -> "
              << (flags_.solo ? std::string("(solo)") : config_.network.peer) << ", predictor "
              << predictor::to_string(link_->remote_link().method())
              << (config_.emulator.resolved.empty() ? std::string() : ", netem \"" + config_.emulator.resolved + "\"")
              << std::endl;
  }

  // Until duration_s passes or SIGINT/SIGTERM; SIGUSR1 switches the predictor; the VE channel
  // is served and link changes are printed on the way.
  void monitor(const sigset_t& signals) {
    const auto deadline = config_.duration_s > 0.0
                              ? t0_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                          std::chrono::duration<double>(config_.duration_s))
                              : std::chrono::steady_clock::time_point::max();
    core::LinkState last_status = core::LinkState::down;
    while (std::chrono::steady_clock::now() < deadline) {
      const timespec wait{0, ve_ ? static_cast<long>(ve_->service_period().count()) : 100'000'000L};
      const int sig = sigtimedwait(&signals, nullptr, &wait);
      if (sig == SIGINT || sig == SIGTERM) break;
      if (sig == SIGUSR1) {
        const predictor::Method m = predictor::next_method(link_->remote_link().method());
        link_->remote_link().set_method(m);
        std::cout << config_.name << ": predictor -> " << predictor::to_string(m) << std::endl;
      }
      if (ve_) ve_->service();
      const core::LinkState s = link_->status();
      if (s != last_status) {
        std::cout << config_.name << ": link " << core::to_string(s) << std::endl;
        last_status = s;
      }
    }
  }

  // Clean stop: ramp the force down (immediate if the link is down), then stop the servo,
  // the VE channel, the link (it says bye to the peer) and the log.
  void stop() {
    site_.controller().request_stop();
    const auto ramp_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (!site_.controller().stopped() && std::chrono::steady_clock::now() < ramp_deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    servo_.stop();
    ran_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    if (baseline_) {
      baseline_->stop();
      host_after_ = read_host_counters();
    }
    if (ve_) ve_->stop();
    link_->stop();
    if (log_) log_->close();
  }

  [[nodiscard]] SiteReport report() {
    SiteReport r;
    r.role = std::string(to_string(config_.role));
    r.name = config_.name;
    r.realtime = servo_.realtime_report();
    r.rate_hz = config_.servo.rate_hz;
    r.duration_s = ran_s_;
    const ServoTiming& t = servo_.timing();
    r.period = t.period().summary();
    r.compute = t.compute().summary();
    r.lateness = t.lateness().summary();
    r.ticks = t.ticks();
    r.overruns = t.overruns();
    r.missed = t.missed();
    r.device = std::string(site_.device().name());
    r.force_limit_n = site_.device().force_limit_n();
    r.device_counters = site_.device().counters();
    r.faults = site_.loop().faults();
    r.predictor = predictor::to_string(link_->remote_link().method());
    r.link_status = std::string(core::to_string(site_.loop().last().remote.status));
    r.delay_ms = site_.controller().filtered_delay_ms();
    r.link = site_.loop().last().remote.counters;
    r.peer_starving_ticks = site_.controller().peer_starving_ticks();
    r.link_json = link_->stats_json();
    add_passivity(r, site_.passivity(), site_.oscillation());
    if (baseline_) add_host(r, t);
    if (log_) {
      r.log_written = log_->written();
      r.log_dropped = log_->dropped();
    }
    return r;
  }

  // The baseline's figures, the servo's split by its windows and the verdict on the host.
  void add_host(SiteReport& r, const ServoTiming& servo_timing) const {
    HostReport& h = r.host;
    const ServoTiming& b = baseline_->timing();
    h.measured = true;
    h.period = b.period().summary();
    h.lateness = b.lateness().summary();
    h.window_s = core::to_seconds(baseline_->config().window);
    h.servo_with = servo_timing.period_baseline_on().summary();
    h.servo_without = servo_timing.period_baseline_off().summary();
    const core::RealtimeResult& rt = baseline_->realtime_result();
    h.realtime = rt.granted() ? rt.granted_text() : "refused " + rt.refused_text();
    const HostVerdict v = judge_host(h.period, baseline_->config().period, rt, host_before_, host_after_, ran_s_);
    h.holds = v.holds;
    h.verdict = v.line;
  }

  // The end-of-run lines on stdout.
  void print(const SiteReport& r) {
    const std::string security = link_->security_text();
    std::cout << to_text(r) << config_.name << ": " << realtime_text(servo_) << "\n"
              << (security.empty() ? std::string() : config_.name + ": " + security + "\n")
              << (ve_ ? ve_->stats_text() + "\n" : std::string()) << std::flush;
  }

  // The site report plus what only this program knows: real time, the VE channel, a clock step.
  [[nodiscard]] nlohmann::ordered_json stats(const SiteReport& r) {
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(to_json(r));
    j["realtime"] = realtime_json(servo_);
    if (ve_) j["ve"] = ve_->stats_json();
    if (step_.any())
      j["fault_injection"] = {{"clock_step_s", core::to_seconds(step_.by)},
                              {"clock_step_at_s", core::to_seconds(step_.at)},
                              {"clock_step_host_s", core::to_seconds(clock_.step_time())}};
    return j;
  }

 private:
  const HrtcConfig& config_;
  const Flags& flags_;
  const ClockStep step_;
  core::SteadyClock host_clock_;
  const SteppedClock clock_;
  std::unique_ptr<SiteLink> link_;
  std::unique_ptr<PositionLog> log_;
  std::unique_ptr<VeBridge> ve_;
  Site site_;
  ServoThread servo_;
  std::unique_ptr<HostBaseline> baseline_;  // null: servo.host_baseline false
  HostCounters host_before_{}, host_after_{};
  std::chrono::steady_clock::time_point t0_{};
  double ran_s_ = 0.0;
};

// A port another program (or another user's session) holds: which setting moves it.
std::string port_hint(const std::string& what, const HrtcConfig& config) {
  if (what.find("in use") == std::string::npos) return {};
  if (what.find("VeLinkServer") != std::string::npos)
    return "; the VE port " + config.network.ve_listen + " is taken: choose another with --ve-listen 127.0.0.1:PORT "
           "(or --set network.ve_listen=127.0.0.1:PORT; port 0 picks a free one)";
  return "; the UDP port " + config.network.local + " is taken: choose another with --local a.b.c.d:PORT "
         "(or --set network.local=a.b.c.d:PORT) and give the peer site the same as its --peer";
}

// Runs the site to its end; the exit code.
int run_site(const HrtcConfig& config, const Flags& flags, const ClockStep& step, const sigset_t& signals) {
  SiteRun site(config, flags, step);
  site.start();
  site.monitor(signals);
  site.stop();
  const SiteReport r = site.report();
  site.print(r);
  if (config.log.stats_json.empty()) return 0;
  std::ofstream out(config.log.stats_json);
  out << site.stats(r).dump() << "\n";
  if (!out) throw IoError("cannot write " + config.log.stats_json);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hrtc: one haptic telementoring site (servo thread, haptic channel, clock sync)", "hrtc"};
  app.option_defaults()->always_capture_default();
  Flags flags;
  declare_flags(app, flags);
  app.footer("Without --config the built-in defaults are used; configs/ (netem profiles) is found as $TELEMENTOR_CONFIGS,\n"
             "share/telementor/configs beside the binary, or the source tree it was built from. Flags override the config;\n"
             "an empty default means the config's value.\n"
             "Example:\n  hrtc --config configs/mentor.yaml --key-file site.key --ve-listen 127.0.0.1:7600 --duration 60s\n"
             "The position log's columns are listed in the README (\"Log files\").\n"
             "Exit codes: 0 ok, 1 run-time failure, 2 bad usage or input.");
  if (const std::optional<int> done = core::parse_command_line(app, argc, argv, "hrtc")) return *done;

  HrtcConfig config;
  ClockStep step;
  try {
    step = clock_step_of(flags);
    config = site_config(flags, overrides_of(flags));
  } catch (const Error& e) {  // UsageError, ConfigError: exit 2
    std::cerr << "hrtc: " << e.what() << "\n";
    return exit_code(e);
  }
  const sigset_t signals = block_signals();
  try {
    return run_site(config, flags, step, signals);
  } catch (const Error& e) {  // a key or VE token file refused at set-up is bad input: exit 2; a taken port 1
    std::cerr << "hrtc: " << config.name << ": " << e.what() << port_hint(e.what(), config) << "\n";
    return exit_code(e);
  } catch (const std::exception& e) {
    std::cerr << "hrtc: " << config.name << ": " << e.what() << port_hint(e.what(), config) << "\n";
    return 1;
  }
}
