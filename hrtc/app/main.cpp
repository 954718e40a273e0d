// hrtc: one telementoring site (mentor or trainee) — the servo thread driving the local
// stylus, the haptic channel to the peer site, clock sync and the position log — until
// SIGINT/SIGTERM (or --duration), then a clean stop: force ramped to zero, bye sent,
// stats printed (and written as JSON with --stats-json).
//
//   hrtc --config configs/mentor.yaml
//   hrtc --config configs/trainee.yaml --predictor kf4 --position-log /tmp/t.csv
//   hrtc --config configs/mentor.yaml --ve-listen 127.0.0.1:7600   # VE station: ve_station --hrtc 127.0.0.1:7600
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

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "site_link.hpp"
#include "stepped_clock.hpp"
#include "ve_bridge.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/hrtc/site.hpp"

using namespace telementor;
using namespace telementor::hrtc;

namespace {

// What the servo thread asked of the OS and got, for the stats JSON ("realtime").
nlohmann::json realtime_json(const ServoThread& servo) {
  const core::RealtimeResult& r = servo.realtime_result();
  auto setting = [](const core::RealtimeSetting& s) {
    return nlohmann::json{{"requested", s.requested}, {"granted", s.granted}, {"error", s.error ? s.error.message() : ""}};
  };
  nlohmann::json j{{"policy", core::to_string(servo.config().realtime_policy)},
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hrtc: one haptic telementoring site (servo thread, haptic channel, clock sync)", "hrtc"};
  std::string config_path;
  std::vector<std::string> sets;
  std::string role, local, peer, predictor_name, netem, position_log, stats_json, script, text, ve_listen, ve_port_file;
  std::string duration;
  bool solo = false;
  app.add_option("-c,--config", config_path, "site configuration (YAML), e.g. configs/mentor.yaml")->check(CLI::ExistingFile);
  app.add_option("--set", sets, "override a key: --set network.peer=127.0.0.1:47002 (repeatable)");
  app.add_option("--role", role, "mentor | trainee (role)");
  app.add_option("--local", local, "UDP bind address a.b.c.d:port (network.local)");
  app.add_option("--peer", peer, "peer address a.b.c.d:port (network.peer)");
  app.add_option("--predictor", predictor_name, predictor::method_names(" | ") + " (predictor.method)");
  app.add_option("--netem", netem, "egress impairment, tc-netem syntax (emulator.netem)");
  app.add_option("--duration", duration, "stop after this long, e.g. 30s or 2min (duration_s; 0s = until a signal)");
  app.add_option("--script", script, "letters | via_points | csv (hand.script)");
  app.add_option("--text", text, "letters to write (hand.text)");
  app.add_option("--position-log", position_log, "write t,x,y,z of the stylus here (log.position_csv)");
  app.add_option("--stats-json", stats_json, "write the end-of-run stats as JSON here (log.stats_json)");
  CLI::Option* ve_listen_opt = app.add_option(
      "--ve-listen", ve_listen, "TCP address for the VE station, a.b.c.d:port (network.ve_listen; port 0 = any; \"\" = none)");
  app.add_option("--ve-port-file", ve_port_file, "write the VE channel's actual TCP port here once it listens");
  app.add_flag("--solo", solo, "no peer: run the servo alone (guiding force stays zero)");
  std::string key_file;
  app.add_option("--key-file", key_file, "session key file, mode 0600 (network.key_file; make one: telementor keygen -o FILE)");
  std::string clock_step_at, clock_step;
  const char* faults = "Fault injection (testing only)";
  app.add_option("--clock-step-at", clock_step_at, "when to step this site's clock, after start (e.g. 3s)")->group(faults);
  app.add_option("--clock-step", clock_step, "by how much (e.g. 1s, -1s): servo, link and VE see it, the position log not")
      ->group(faults);
  CLI11_PARSE(app, argc, argv);

  core::Nanos step_at{0}, step_by{0};
  if (clock_step.empty() != clock_step_at.empty()) {
    std::cerr << "hrtc: --clock-step and --clock-step-at go together\n";
    return 2;
  }
  // Every duration flag by the one rule (core/duration.hpp): a unit is required.
  auto duration_flag = [](const char* flag, const std::string& text, core::DurationRule rule, core::Nanos& out) {
    std::string why;
    const std::optional<core::Nanos> d = core::parse_duration(text, rule, &why);
    if (!d) std::cerr << "hrtc: " << flag << ": " << why << "\n";
    else out = *d;
    return d.has_value();
  };
  if (!clock_step.empty() && (!duration_flag("--clock-step-at", clock_step_at, {}, step_at) ||
                              !duration_flag("--clock-step", clock_step, {.allow_zero = true, .allow_negative = true}, step_by)))
    return 2;
  core::Nanos run_for{0};
  if (!duration.empty() && !duration_flag("--duration", duration, {}, run_for)) return 2;

  std::vector<ConfigOverride> overrides;
  for (const std::string& s : sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) {
      std::cerr << "hrtc: --set " << s << ": expected key=value\n";
      return 2;
    }
    overrides.push_back({s.substr(0, eq), s.substr(eq + 1)});
  }
  auto set = [&](const char* key, const std::string& v) {
    if (!v.empty()) overrides.push_back({key, v});
  };
  set("role", role);
  set("network.local", local);
  set("network.peer", peer);
  if (ve_listen_opt->count() > 0) overrides.push_back({"network.ve_listen", ve_listen.empty() ? "\"\"" : ve_listen});
  set("predictor.method", predictor_name);
  if (!netem.empty()) overrides.push_back({"emulator.netem", "\"" + netem + "\""});
  set("hand.script", script);
  set("hand.text", text);
  set("log.position_csv", position_log);
  set("log.stats_json", stats_json);
  if (!duration.empty()) overrides.push_back({"duration_s", std::to_string(core::to_seconds(run_for))});
  if (!key_file.empty()) {
    // Relative to where hrtc was started (unlike the key in a config, which is relative to it).
    std::string quoted;
    for (const char ch : std::filesystem::absolute(key_file).lexically_normal().string()) {
      if (ch == '"' || ch == '\\') quoted += '\\';
      quoted += ch;
    }
    overrides.push_back({"network.key_file", "\"" + quoted + "\""});
  }

  HrtcConfig config;
  try {
    config = config_path.empty() ? parse_config("", "<defaults>", std::filesystem::current_path() / "configs", overrides)
                                 : load_config(config_path, overrides);
  } catch (const telementor::ConfigError& e) {
    std::cerr << "hrtc: " << e.what() << "\n";
    return 2;
  }

  // Signals are taken synchronously by this thread only: block them before any thread exists.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGUSR1);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  try {
    core::SteadyClock host_clock;
    // Without a step the decorator adds nothing (a step of 0 at 0).
    const SteppedClock clock(host_clock, step_at, step_by);
    if (step_by != core::Nanos{0})
      std::cout << config.name << ": fault injection: clock steps by " << core::to_seconds(step_by) << " s at "
                << core::to_seconds(step_at) << " s" << std::endl;
    std::unique_ptr<SiteLink> link = make_site_link(config, clock, solo);
    std::unique_ptr<PositionLog> log;
    if (!config.log.position_csv.empty())
      log = std::make_unique<PositionLog>(config.log.position_csv, config.log.every_n_ticks, host_clock);
    // The VE bridge sees every tick first and hands it on to the position log.
    std::unique_ptr<VeBridge> ve;
    if (!config.network.ve_listen.empty())
      ve = std::make_unique<VeBridge>(VeBridgeSettings::from(config), *link, clock, log.get());
    Site site(config, link->remote_link(), ve ? static_cast<TickObserver*>(ve.get()) : log.get());
    ServoThread servo(config.servo.thread);
    if (ve) {
      ve->attach(site.controller());
      ve->start();
      std::cout << config.name << ": VE station channel on " << VeBridgeSettings::from(config).bind_address << ":"
                << ve->port() << std::endl;
      if (!ve_port_file.empty()) {
        // Written whole and renamed, so a reader never sees half a number.
        { std::ofstream(ve_port_file + ".tmp") << ve->port() << "\n"; }
        std::filesystem::rename(ve_port_file + ".tmp", ve_port_file);
      }
    }

    // The servo first: taking SCHED_FIFO and mlockall can stall the whole process for a
    // while, and a link already talking would stamp what arrives meanwhile late — a clock
    // offset and a T_d^max off by the stall. Until the link starts the servo sees it down
    // and commands no force.
    const auto t0 = std::chrono::steady_clock::now();
    servo.start(site.loop(), clock);
    link->start();
    std::cout << config.name << ": " << servo.realtime_report() << "\n"
              << config.name << ": " << to_string(config.role) << " on " << config.network.local << " -> "
              << (solo ? std::string("(solo)") : config.network.peer) << ", predictor "
              << predictor::to_string(link->remote_link().method())
              << (config.emulator.resolved.empty() ? std::string() : ", netem \"" + config.emulator.resolved + "\"")
              << std::endl;

    const auto deadline = config.duration_s > 0.0 ? t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                             std::chrono::duration<double>(config.duration_s))
                                                   : std::chrono::steady_clock::time_point::max();
    core::LinkState last_status = core::LinkState::down;
    while (std::chrono::steady_clock::now() < deadline) {
      const timespec wait{0, ve ? static_cast<long>(ve->service_period().count()) : 100'000'000L};
      const int sig = sigtimedwait(&signals, nullptr, &wait);
      if (sig == SIGINT || sig == SIGTERM) break;
      if (sig == SIGUSR1) {
        const predictor::Method m = predictor::next_method(link->remote_link().method());
        link->remote_link().set_method(m);
        std::cout << config.name << ": predictor -> " << predictor::to_string(m) << std::endl;
      }
      if (ve) ve->service();
      const core::LinkState s = link->status();
      if (s != last_status) {
        std::cout << config.name << ": link " << core::to_string(s) << std::endl;
        last_status = s;
      }
    }

    // Clean stop: ramp the force down (immediate if the link is down), then stop the servo.
    site.controller().request_stop();
    const auto ramp_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (!site.controller().stopped() && std::chrono::steady_clock::now() < ramp_deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    servo.stop();
    const double ran_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (ve) ve->stop();
    link->stop();  // says bye to the peer
    if (log) log->close();

    SiteReport r;
    r.role = std::string(to_string(config.role));
    r.name = config.name;
    r.realtime = servo.realtime_report();
    r.rate_hz = config.servo.rate_hz;
    r.duration_s = ran_s;
    r.period = servo.timing().period().summary();
    r.compute = servo.timing().compute().summary();
    r.lateness = servo.timing().lateness().summary();
    r.ticks = servo.timing().ticks();
    r.overruns = servo.timing().overruns();
    r.missed = servo.timing().missed();
    r.device = std::string(site.device().name());
    r.force_limit_n = site.device().force_limit_n();
    r.device_counters = site.device().counters();
    r.faults = site.loop().faults();
    r.predictor = predictor::to_string(link->remote_link().method());
    r.link_status = std::string(core::to_string(site.loop().last().remote.status));
    r.delay_ms = site.controller().filtered_delay_ms();
    r.link = site.loop().last().remote.counters;
    r.link_json = link->stats_json();
    if (log) {
      r.log_written = log->written();
      r.log_dropped = log->dropped();
    }
    const std::string security = link->security_text();
    std::cout << to_text(r) << config.name << ": " << realtime_text(servo) << "\n"
              << (security.empty() ? std::string() : config.name + ": " + security + "\n")
              << (ve ? ve->stats_text() + "\n" : std::string()) << std::flush;
    if (!config.log.stats_json.empty()) {
      std::ofstream out(config.log.stats_json);
      std::string json = to_json(r);
      if (json.size() > 1 && json.back() == '}') json.insert(json.size() - 1, ",\"realtime\":" + realtime_json(servo).dump());
      if (ve && json.size() > 1 && json.back() == '}') json.insert(json.size() - 1, ",\"ve\":" + ve->stats_json());
      if (step_by != core::Nanos{0} && json.size() > 1 && json.back() == '}') {
        std::ostringstream f;
        f << ",\"fault_injection\":{\"clock_step_s\":" << core::to_seconds(step_by) << ",\"clock_step_at_s\":" << core::to_seconds(step_at)
          << ",\"clock_step_host_s\":" << core::to_seconds(clock.step_time()) << "}";
        json.insert(json.size() - 1, f.str());
      }
      out << json << "\n";
      if (!out) {
        std::cerr << "hrtc: cannot write " << config.log.stats_json << "\n";
        return 1;
      }
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hrtc: " << config.name << ": " << e.what() << "\n";
    return 1;
  }
}
