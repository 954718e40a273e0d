// telementor pair: a mentor and a trainee hrtc process on 127.0.0.1, a scripted session
// between them over an emulated network, then the trainee's tracking RMSE against the
// mentor (per axis, on the common timeline), both directions' link counters and both
// servo threads' timing.
//
//   telementor pair --delay 50ms --jitter 10ms --loss 1% --predictor adaptive --duration 20s
//   telementor pair --netem "delay 30ms 5ms loss gemodel 1% 30%" --json
//   telementor pair --observers 2 --observers-after 1s --duration 10s   # + VE stations, observers
//   telementor pair --web --duration 60s   # each station's page and one observer's, URLs printed
//
// Unless --no-ve, each hrtc also gets its VE station (ve_station --hrtc, on one DDS domain
// chosen per session), and --observers K adds K observers that record the session; a VE
// station that dies is restarted (the hrtcs never notice beyond a reconnect). The report
// gains "stations" and "observers": poses received per role and DDS latency p50/p99.
//
// The haptic link is authenticated: pair makes a fresh session key (mode 0600) in the run
// directory and a random session id for every run and hands both to the two hrtcs
// (--key-file, network.session_id), unless --key-file names a key to use or --no-auth.
// Each site's drops by reason (bad MAC, replayed, ...) are in the report.

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "files.hpp"
#include "session.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/core/process.hpp"
#include "telementor/error.hpp"
#include "telementor/security/key_file.hpp"
#include "telementor/hrtc/config.hpp"
#include "telementor/hrtc/configs_dir.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/predictor/method.hpp"
#include "telementor/predictor/csv.hpp"

namespace telementor::cli {
namespace {

namespace fs = std::filesystem;

// A duration flag (flags.hpp), in seconds.
double parse_duration_s(const std::string& text, const char* flag) { return core::to_seconds(duration_flag(flag, text)); }

// "1%", "1" → percent.
double parse_percent(const std::string& text, const char* flag) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (...) {
    throw telementor::UsageError(std::string(flag) + ": expected a percentage like 1%, got '" + text + "'");
  }
  const std::string rest = text.substr(used);
  if (!(rest.empty() || rest == "%") || !(v >= 0.0 && v <= 100.0))
    throw telementor::UsageError(std::string(flag) + ": expected a percentage in [0, 100], got '" + text + "'");
  return v;
}

std::string ms_text(double s) {
  std::ostringstream o;
  o << s * 1e3 << "ms";
  return o.str();
}

fs::path self_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

fs::path find_hrtc(const std::string& given) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("TELEMENTOR_HRTC")) return env;
  for (const fs::path& p : {self_dir() / ".." / "hrtc" / "hrtc", self_dir() / "hrtc"})
    if (fs::exists(p)) return fs::weakly_canonical(p);
  return "hrtc";  // PATH
}

// ve_station: given, $TELEMENTOR_VE_STATION, the build tree next to tools/, then PATH.
// Empty when none is found (pair then runs without VE stations unless they were asked for).
fs::path find_ve_station(const std::string& given) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("TELEMENTOR_VE_STATION")) return env;
  for (const fs::path& p : {self_dir() / ".." / "ve_station" / "ve_station", self_dir() / "ve_station"})
    if (fs::exists(p)) return fs::weakly_canonical(p);
  for (const char* dir : {"/usr/local/bin", "/usr/bin"})
    if (fs::exists(fs::path(dir) / "ve_station")) return fs::path(dir) / "ve_station";
  return {};
}


// An hrtc's --stats-json; its output's tail in the error when it wrote none.
nlohmann::json read_json(const fs::path& p, const std::string& name, const core::ChildProcess& c) {
  std::ifstream in(p);
  if (!in) throw telementor::RunError("" + name + " wrote no stats (" + p.string() + "); its output:\n" + c.output(2000));
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw telementor::RunError("" + name + " stats " + p.string() + " are not JSON: " + e.what());
  }
}

// A figure from a site's stats JSON as a person reads it: six significant digits (a period
// of 1175.5520000000001 us prints as 1175.55), integers as they are, null as "-".
std::string num(const nlohmann::json& v) {
  if (v.is_number_float()) {
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", v.get<double>());
    return b;
  }
  return v.is_null() ? "-" : v.dump();
}

// Waits for `file` to hold a port number written by `c`; fails if it exits first.
std::uint16_t wait_port_file(const fs::path& file, const std::string& name, core::ChildProcess& c,
                             std::chrono::milliseconds timeout) {
  std::optional<std::uint16_t> port;
  const auto have_port = [&] { return (port = core::read_port_file(file)).has_value(); };
  switch (core::wait_until(have_port, timeout, &c, std::chrono::milliseconds(20))) {
    case core::WaitResult::ready: return *port;
    case core::WaitResult::exited:
      throw telementor::RunError("" + name + " exited before its VE channel was up; its output:\n" + c.output(2000));
    case core::WaitResult::timed_out: break;
  }
  throw telementor::RunError("" + name + " did not report its VE port in " + file.string());
}

// A VE station or observer that pair keeps running for the whole session.
struct Station {
  std::string name;  // file stem in the out dir
  std::vector<std::string> args;
  int restarts = 0;
  std::optional<core::ChildProcess> child;
};

void write_pid(const fs::path& dir, const Station& s) {
  std::ofstream(dir / (s.name + ".pid.tmp")) << s.child->pid() << "\n";
  fs::rename(dir / (s.name + ".pid.tmp"), dir / (s.name + ".pid"));
}

void start_station(Station& s, const fs::path& exe, const fs::path& dir) {
  const fs::path out = dir / (s.name + (s.restarts == 0 ? std::string() : ".r" + std::to_string(s.restarts)) + ".out");
  s.child.emplace(exe, s.args, core::SpawnOptions{.output = out, .search_path = true});
  write_pid(dir, s);
}

// What a station's --stats-json says, trimmed to the report's shape.
nlohmann::json station_report(const Station& s, const fs::path& dir) {
  nlohmann::json j;
  j["name"] = s.name;
  j["restarts"] = s.restarts;
  std::ifstream in(dir / (s.name + ".json"));
  if (!in) throw telementor::RunError("" + s.name + " wrote no stats; its output:\n" + s.child->output(2000));
  const nlohmann::json st = nlohmann::json::parse(in);
  for (const char* k : {"role", "station_id", "poses_received", "dds_latency_ms", "by_role", "first_session_ms",
                        "first_pose_ms", "poses_published", "hrtc"})
    if (st.contains(k)) j[k] = st[k];
  return j;
}

// "security: key ab12..., session 7; accepted N, dropped M (bad_mac 3, replayed 2)" from an
// hrtc's stats (link.detail.security); reasons with zero counts are left out.
std::string security_line(const nlohmann::json& site) {
  const nlohmann::json* sec = nullptr;
  if (site.contains("link") && site["link"].contains("detail") && site["link"]["detail"].contains("security"))
    sec = &site["link"]["detail"]["security"];
  if (sec == nullptr) return "security: (not reported)";
  if (!sec->value("authenticate", false)) return "security: not authenticated (network.authenticate: false)";
  std::string text = "security: key " + sec->value("key_fingerprint", std::string("?")) + ", session " +
                     std::to_string(sec->value("session_id", 0u)) + "; accepted " +
                     std::to_string(sec->value("accepted", std::uint64_t{0})) + ", dropped " +
                     std::to_string(sec->value("dropped", std::uint64_t{0}));
  std::string reasons;
  for (const auto& [reason, n] : (*sec)["dropped_by_reason"].items())
    if (n.get<std::uint64_t>() > 0)
      reasons += (reasons.empty() ? "" : ", ") + reason + " " + std::to_string(n.get<std::uint64_t>());
  return text + (reasons.empty() ? "" : " (" + reasons + ")");
}

// "host baseline p99 1146 us, p99.9 ...; servo excess over host p99 +39 us, ..." from a site's
// servo stats (servo.host_baseline_us, period_us.excess_over_host, baseline_perturbation_us);
// "" from an hrtc that ran none.
std::string host_line(const nlohmann::json& servo) {
  if (!servo.contains("host_baseline_us") || !servo["period_us"].contains("excess_over_host")) return {};
  const nlohmann::json& b = servo["host_baseline_us"];
  const nlohmann::json& x = servo["period_us"]["excess_over_host"];
  std::string line = "host baseline period p99 " + num(b["p99"]) + " us, p99.9 " + num(b["p999"]) + ", max " + num(b["max"]) +
                     "; servo excess over host p99 " + num(x["p99"]) + " us, p99.9 " + num(x["p999"]);
  if (servo.contains("baseline_perturbation_us")) {
    const nlohmann::json& p = servo["baseline_perturbation_us"];
    line.append("; servo p99 with the baseline running ")
        .append(num(p["period_with_baseline_us"]["p99"]))
        .append(" us, without ")
        .append(num(p["period_without_baseline_us"]["p99"]));
  }
  return line;
}

// The host verdict of a site whose host cannot hold the servo rate ("" when it can or was not judged).
std::string host_cannot_line(const nlohmann::json& site) {
  if (!site.contains("servo") || !site["servo"].contains("host")) return {};
  const nlohmann::json& h = site["servo"]["host"];
  if (h.value("holds_rate", true)) return {};
  return site.value("name", std::string("?")) + ": " + h.value("verdict", std::string());
}

struct Options {
  std::string delay = "0ms", jitter = "0ms", loss = "0%", netem, predictor = "adaptive", duration = "20s",
              script = "letters", text, skip = "2s", hrtc, configs, out_dir, mentor_config, trainee_config;
  std::vector<std::string> mentor_sets, trainee_sets;
  bool json = false;
  bool solo = false;
  bool no_ve = false;
  bool no_auth = false;
  bool web = false;
  std::string key_file;
  int observers = 0;
  int domain = -1;
  std::string observers_after = "0s", ve_station;
};

// The session as the flags ask for it, checked, with the programs, ports, run directory and
// session key it needs.
struct Plan {
  double duration_s = 0.0, skip_s = 0.0, observers_after_s = 0.0;
  std::string netem;  // both directions' emulator, "" = none
  fs::path hrtc, mentor_config, trainee_config;
  fs::path ve_station;  // empty: no VE stations
  fs::path dir;         // logs, stats, key
  std::string mentor_address, trainee_address;
  std::vector<std::string> auth_args;  // for both hrtcs
  fs::path ve_key;                     // what the VE stations prove they hold (the session key or a VE token)
  [[nodiscard]] bool with_ve() const { return !ve_station.empty(); }
};

// The durations and counts of the flags, each checked against the others.
void check_flags(const Options& o, Plan& p) {
  p.duration_s = parse_duration_s(o.duration, "--duration");
  p.skip_s = parse_duration_s(o.skip, "--skip");
  if (p.duration_s <= p.skip_s) throw telementor::UsageError("--duration must be longer than --skip (" + o.skip + ")");
  p.observers_after_s = parse_duration_s(o.observers_after, "--observers-after");
  if (o.observers < 0 || o.observers > 14) throw telementor::UsageError("--observers: expected 0..14 (16 participants per domain)");
  if (o.no_ve && o.observers > 0) throw telementor::UsageError("--observers needs the VE stations (drop --no-ve)");
  if (o.no_ve && o.web) throw telementor::UsageError("--web needs the VE stations (drop --no-ve)");
  if (o.domain != -1 && (o.domain < 0 || o.domain > 232)) throw telementor::UsageError("--domain: expected 0..232");
  if (p.observers_after_s >= p.duration_s && o.observers > 0)
    throw telementor::UsageError("--observers-after must be shorter than --duration");
  if (o.no_auth && !o.key_file.empty()) throw telementor::UsageError("--key-file and --no-auth contradict each other");
  if (!predictor::parse_method(o.predictor))
    throw telementor::UsageError("--predictor: unknown method '" + o.predictor + "' (expected " +
                                 predictor::method_names(", ", " or ") + ")");
}

// Each site's config with its overrides, loaded as its hrtc will load it: a bad file, key or
// value is refused here, before any process starts (ConfigError, exit 2).
void check_configs(const Options& o, const Plan& p) {
  std::vector<hrtc::ConfigOverride> mentor = hrtc::parse_overrides(o.mentor_sets, "--mentor-set");
  std::vector<hrtc::ConfigOverride> trainee = hrtc::parse_overrides(o.trainee_sets, "--trainee-set");
  mentor.push_back({"hand.script", o.script});
  if (!o.text.empty()) mentor.push_back({"hand.text", o.text});
  (void)hrtc::load_config(p.mentor_config, mentor);
  (void)hrtc::load_config(p.trainee_config, trainee);
}

// --netem, or one built from --delay, --jitter and --loss (checked either way).
std::string netem_of(const Options& o) {
  const double delay_s = parse_duration_s(o.delay, "--delay");
  const double jitter_s = parse_duration_s(o.jitter, "--jitter");
  const double loss_pct = parse_percent(o.loss, "--loss");
  if (!o.netem.empty()) return o.netem;
  std::string netem;
  if (delay_s > 0.0 || jitter_s > 0.0) netem = "delay " + ms_text(delay_s) + (jitter_s > 0.0 ? " " + ms_text(jitter_s) : "");
  if (loss_pct > 0.0) netem += (netem.empty() ? "" : " ") + std::string("loss random ") + fixed(loss_pct, 4) + "%";
  return netem;
}

// The hrtc, its configs and the ve_station (unless --no-ve, or none is found and none was asked for).
void find_programs(const Options& o, Plan& p) {
  p.hrtc = find_hrtc(o.hrtc);
  const fs::path configs = find_configs(o.configs);
  p.mentor_config = o.mentor_config.empty() ? configs / "mentor.yaml" : fs::path(o.mentor_config);
  p.trainee_config = o.trainee_config.empty() ? configs / "trainee.yaml" : fs::path(o.trainee_config);
  if (o.no_ve) return;
  p.ve_station = find_ve_station(o.ve_station);
  if (p.ve_station.empty() && (o.observers > 0 || o.web || !o.ve_station.empty()))
    throw telementor::UsageError("cannot find ve_station: give --ve-station FILE or set TELEMENTOR_VE_STATION");
  if (p.ve_station.empty()) std::cerr << "telementor pair: no ve_station found; running without VE stations (as --no-ve)\n";
}

fs::path make_run_dir(const std::string& given) {
  if (!given.empty()) {
    fs::create_directories(given);
    return given;
  }
  std::string tmpl = (fs::temp_directory_path() / "telementor-pair-XXXXXX").string();
  if (::mkdtemp(tmpl.data()) == nullptr)
    throw telementor::IoError("cannot make a temporary directory", std::error_code(errno, std::system_category()));
  return tmpl;
}

// One key and session id for both sites, new each run: datagrams recorded in an earlier
// run can never be replayed into this one (docs/security.md, "Sequence numbers across restarts").
std::vector<std::string> auth_args(const Options& o, const fs::path& dir) {
  if (o.no_auth) return {"--set", "network.authenticate=false"};
  fs::path key = o.key_file;
  if (key.empty()) {
    key = dir / "session.key";
    security::write_key_file(key, security::SessionKey::generate(), /*overwrite=*/true);
  }
  std::random_device rd;
  const std::uint32_t session_id = static_cast<std::uint32_t>(rd());
  return {"--key-file", fs::absolute(key).string(), "--set", "network.authenticate=true",
          "--set", "network.session_id=" + std::to_string(session_id)};
}

Plan plan_session(const Options& o) {
  Plan p;
  p.netem = netem_of(o);
  check_flags(o, p);
  find_programs(o, p);
  check_configs(o, p);
  p.dir = make_run_dir(o.out_dir);
  const std::vector<std::uint16_t> ports = core::free_udp_ports(2);
  p.mentor_address = "127.0.0.1:" + std::to_string(ports[0]);
  p.trainee_address = "127.0.0.1:" + std::to_string(ports[1]);
  p.auth_args = auth_args(o, p.dir);
  if (p.with_ve()) {
    // The VE channel always asks its station for proof of a key (docs/security.md): the
    // session key, or without one (--no-auth) a VE token made for the run.
    const auto k = std::find(p.auth_args.begin(), p.auth_args.end(), "--key-file");
    if (k != p.auth_args.end()) {
      p.ve_key = *(k + 1);
    } else {
      p.ve_key = fs::absolute(p.dir / "ve.token");
      security::write_key_file(p.ve_key, security::SessionKey::generate(), /*overwrite=*/true);
      p.auth_args.insert(p.auth_args.end(), {"--set", "network.ve_token_file=" + p.ve_key.string()});
    }
  }
  return p;
}

// One site's hrtc command line.
std::vector<std::string> hrtc_args(const Options& o, const Plan& p, const std::string& who) {
  const bool mentor = who == "mentor";
  const fs::path& cfg = mentor ? p.mentor_config : p.trainee_config;
  std::vector<std::string> a{"--config", cfg.string(), "--local", mentor ? p.mentor_address : p.trainee_address,
                             "--peer", mentor ? p.trainee_address : p.mentor_address, "--predictor", o.predictor,
                             "--position-log", (p.dir / (who + ".csv")).string(), "--stats-json",
                             (p.dir / (who + ".json")).string(), "--duration", "0s"};
  if (!p.netem.empty()) a.insert(a.end(), {"--netem", p.netem});
  if (o.solo) a.emplace_back("--solo");
  a.insert(a.end(), p.auth_args.begin(), p.auth_args.end());
  if (p.with_ve()) a.insert(a.end(), {"--ve-listen", "127.0.0.1:0", "--ve-port-file", (p.dir / (who + ".ve_port")).string()});
  else a.insert(a.end(), {"--set", "network.ve_listen=\"\""});
  for (const std::string& s : mentor ? o.mentor_sets : o.trainee_sets) a.insert(a.end(), {"--set", s});
  if (mentor) {
    a.insert(a.end(), {"--script", o.script});
    if (!o.text.empty()) a.insert(a.end(), {"--text", o.text});
  }
  return a;
}

// Everything pair runs: the two hrtcs, their VE stations, the observers.
struct Session {
  core::ChildProcess mentor, trainee;
  std::vector<Station> stations, observers;
  int domain = -1;  // DDS domain of the VE stations

  // Stations first, so they leave the scene cleanly while their hrtcs are still up. Returns
  // whether each hrtc (mentor, trainee) stopped within its grace.
  std::pair<bool, bool> stop(std::chrono::milliseconds grace) {
    std::vector<core::ChildProcess*> list;
    for (std::vector<Station>* group : {&observers, &stations})
      for (Station& s : *group) list.push_back(s.child ? &*s.child : nullptr);
    (void)core::stop_all(list, grace);
    const std::vector<bool> hrtcs = core::stop_all({&mentor, &trainee}, grace);
    return {hrtcs[0], hrtcs[1]};
  }
};

// --web: the station serves its page on a free loopback port and writes its URL to a file.
void add_web_args(const Options& o, const Plan& p, Station& st) {
  if (!o.web) return;
  for (const std::string& a : {std::string("--web"), std::string("127.0.0.1:0"), std::string("--web-url-file"),
                               (p.dir / (st.name + ".url")).string()})
    st.args.push_back(a);
}

// Each hrtc's VE station, on this session's own DDS domain, once the hrtc says its port.
void start_stations(const Options& o, const Plan& p, Session& s) {
  if (o.domain >= 0) {
    s.domain = o.domain;
  } else {
    const std::optional<int> d = core::free_dds_domain();
    if (!d) throw telementor::RunError("every DDS domain 1..100 seems busy; give --domain N");
    s.domain = *d;
  }
  for (auto [c, name] : {std::pair{&s.mentor, "mentor"}, std::pair{&s.trainee, "trainee"}}) {
    const std::string who = name;
    const std::uint16_t port = wait_port_file(p.dir / (who + ".ve_port"), who, *c, std::chrono::seconds(10));
    Station st;
    st.name = who + "_ve";
    st.args = {"--hrtc", "127.0.0.1:" + std::to_string(port), "--domain", std::to_string(s.domain), "--role", who,
               "--key-file", p.ve_key.string(), "--name", who + "-ve", "--view", "plain", "--stats-json", (p.dir / (st.name + ".json")).string()};
    add_web_args(o, p, st);
    start_station(st, p.ve_station, p.dir);
    s.stations.push_back(std::move(st));
  }
}

Session start_session(const Options& o, const Plan& p) {
  auto hrtc = [&](const std::string& who) {
    return core::ChildProcess(p.hrtc, hrtc_args(o, p, who), {.output = p.dir / (who + ".out"), .search_path = true});
  };
  Session s{hrtc("mentor"), hrtc("trainee"), {}, {}, -1};
  if (!p.with_ve()) return s;
  try {
    start_stations(o, p, s);
  } catch (...) {
    (void)s.stop(std::chrono::seconds(5));
    throw;
  }
  return s;
}

void announce(const Options& o, const Plan& p, const Session& s) {
  std::cout << "pair: mentor " << p.mentor_address << " <-> trainee " << p.trainee_address
            << (p.netem.empty() ? "" : ", netem \"" + p.netem + "\"") << ", predictor " << o.predictor << ", "
            << fixed(p.duration_s, 1) << " s"
            << (p.with_ve() ? ", VE stations on DDS domain " + std::to_string(s.domain) +
                                  (o.observers > 0 ? " + " + std::to_string(o.observers) + " observer(s)" : "")
                            : std::string())
            << " (logs in " << p.dir.string() << ")" << std::endl;
}

// Runs the session for its duration: observers join when due, a station that died is
// started again (its hrtc takes the reconnect); a dead hrtc ends the session early.
void supervise(const Options& o, const Plan& p, Session& s) {
  const auto begin = std::chrono::steady_clock::now();
  auto after = [&](double sec) {
    return begin + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(sec));
  };
  const auto until = after(p.duration_s);
  constexpr int kMaxRestarts = 10;
  while (std::chrono::steady_clock::now() < until) {
    if (!s.mentor.running() || !s.trainee.running()) break;
    if (p.with_ve() && s.observers.size() < static_cast<std::size_t>(o.observers + (o.web ? 1 : 0)) &&
        std::chrono::steady_clock::now() >= after(p.observers_after_s)) {
      for (int k = 0; k < o.observers; ++k) {
        Station st;
        st.name = "observer" + std::to_string(k);
        st.args = {"--observe", "--domain", std::to_string(s.domain), "--name", "observer-" + std::to_string(k),
                   "--record", (p.dir / (st.name + ".csv")).string(), "--view", "plain", "--stats-json",
                   (p.dir / (st.name + ".json")).string()};
        start_station(st, p.ve_station, p.dir);
        s.observers.push_back(std::move(st));
      }
    }
    for (std::vector<Station>* group : {&s.stations, &s.observers})
      for (Station& st : *group)
        if (!st.child->running() && st.restarts < kMaxRestarts) {
          ++st.restarts;
          if (!o.json) std::cerr << "telementor pair: " << st.name << " exited (" << st.child->status_text() << "); restarting\n";
          start_station(st, p.ve_station, p.dir);
        }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

// Stops everything; every process must have stopped cleanly, else the run cannot be trusted.
void stop_session(Session& s) {
  const auto [mentor_in_time, trainee_in_time] = s.stop(std::chrono::seconds(5));
  for (auto [c, name, in_time] : {std::tuple{&s.mentor, "mentor", mentor_in_time}, std::tuple{&s.trainee, "trainee", trainee_in_time}})
    if (!c->exited_ok())
      throw telementor::RunError("" + std::string(name) + " did not stop cleanly (" +
                                 (in_time ? c->status_text() : std::string("killed after SIGTERM timeout")) +
                                 "); its output:\n" + c->output(2000));
  for (std::vector<Station>* group : {&s.stations, &s.observers})
    for (const Station& st : *group)
      if (!st.child->exited_ok())
        throw telementor::RunError("" + st.name + " did not stop cleanly (" + st.child->status_text() +
                                   "); its output:\n" + st.child->output(2000));
}

// What the run measured: both sites' stats, the stations', and the trainee's tracking error.
// Under --solo there is no link and nothing to score.
struct Results {
  nlohmann::json mentor, trainee, stations = nlohmann::json::array(), observers = nlohmann::json::array();
  std::optional<SessionFigures> figures;
};

SiteLogs site_logs(const Plan& p, const std::string& who, const nlohmann::json& stats) {
  return {who, p.dir / (who + ".csv"), stats};
}

Results collect(const Options& o, const Plan& p, const Session& s) {
  Results r;
  for (const Station& st : s.stations) r.stations.push_back(station_report(st, p.dir));
  for (const Station& st : s.observers) r.observers.push_back(station_report(st, p.dir));
  r.mentor = read_json(p.dir / "mentor.json", "mentor", s.mentor);
  r.trainee = read_json(p.dir / "trainee.json", "trainee", s.trainee);
  if (o.solo) return r;
  try {
    r.figures = score_session(site_logs(p, "mentor", r.mentor), site_logs(p, "trainee", r.trainee), p.skip_s);
  } catch (const telementor::InputError& e) {  // pair wrote these logs: a fault of the run, not of the input
    throw telementor::RunError(e.what());
  }
  return r;
}

// The run's settings, for report.md.
std::vector<std::string> settings_of(const Options& o, const Plan& p) {
  return {"netem (both directions): " + (p.netem.empty() ? std::string("none") : "`" + p.netem + "`"),
          "predictor: " + o.predictor, "script: " + o.script + (o.text.empty() ? "" : " (`" + o.text + "`)"),
          "duration: " + o.duration + ", skip: " + o.skip, "mentor config: `" + p.mentor_config.string() + "`",
          "trainee config: `" + p.trainee_config.string() + "`",
          "authentication: " + std::string(o.no_auth ? "off" : "on")};
}

void print_json(const Options& o, const Plan& p, const Session& s, const Results& r) {
  nlohmann::json out = r.figures ? figures_json(*r.figures) : nlohmann::json{{"tracking_rmse_mm", nullptr}};
  out["predictor"] = o.predictor;
  out["netem"] = p.netem;
  out["duration_s"] = p.duration_s;
  out["logs"] = p.dir.string();
  if (!o.out_dir.empty() && r.figures) out["report"] = (p.dir / "report.md").string();
  out["mentor"] = r.mentor;
  out["trainee"] = r.trainee;
  if (p.with_ve()) {
    out["dds_domain"] = s.domain;
    out["stations"] = r.stations;
    out["observers"] = r.observers;
  }
  std::cout << out.dump() << std::endl;
}

void print_text(const Results& r) {
  if (r.figures) {
    const hrtc::TrackingResult& t = r.figures->tracking;
    std::cout << "tracking RMSE trainee vs mentor (mm, " << t.samples << " samples over " << fixed(t.to_s - t.from_s, 1)
              << " s, link up " << fixed(100.0 * r.figures->min_up_share(), 1) << "%): x " << fixed(t.rmse_mm.x(), 3) << "  y "
              << fixed(t.rmse_mm.y(), 3) << "  z " << fixed(t.rmse_mm.z(), 3) << "\n";
  } else {
    std::cout << "tracking: not scored (--solo: no link)\n";
  }
  for (const auto* j : {&r.mentor, &r.trainee}) {
    const nlohmann::json& sv = (*j)["servo"];
    const nlohmann::json& l = (*j)["link"];
    std::cout << (*j)["name"].get<std::string>() << ": servo period p50 " << num(sv["period_us"]["p50"]) << " us, p99 "
              << num(sv["period_us"]["p99"]) << ", p99.9 " << num(sv["period_us"]["p999"]) << ", max "
              << num(sv["period_us"]["max"]) << "; compute p99 " << num(sv["compute_us"]["p99"]) << " us; overruns "
              << num(sv["overruns"]) << "\n"
              << "  link (received from the peer): received " << num(l["received"]) << ", lost " << num(l["lost"])
              << ", late " << num(l["late"]) << ", duplicates " << num(l["duplicates"]) << ", held " << num(l["held"])
              << "; sent " << num(l["sent"]) << "; delay " << num(l["delay_ms"]) << " ms\n"
              << "  " << security_line(*j) << "\n";
    if (const std::string host = host_line(sv); !host.empty()) std::cout << "  " << host << "\n";
  }
  // Clamped ticks and a detected oscillation, one line per site (not only in --json).
  for (const auto* j : {&r.mentor, &r.trainee}) std::cout << hrtc::stability_line(*j) << "\n";
  for (const nlohmann::json* list : {&r.stations, &r.observers})
    for (const nlohmann::json& st : *list) {
      const nlohmann::json& lat = st["dds_latency_ms"];
      std::cout << st["name"].get<std::string>() << ": poses received mentor " << st["poses_received"]["mentor"]
                << ", trainee " << st["poses_received"]["trainee"] << "; DDS latency p50 " << fixed(lat["p50"].get<double>(), 3)
                << " ms, p99 " << fixed(lat["p99"].get<double>(), 3) << " ms, max " << fixed(lat["max"].get<double>(), 3) << " ms"
                << (st["restarts"].get<int>() > 0 ? "; restarted " + std::to_string(st["restarts"].get<int>()) + "x" : "")
                << "\n";
    }
}

// --web: one observer with a page too; then every page's URL, printed. Each station keeps
// its port and token when restarted, so an open page reconnects to it with the same rights.
void start_web(const Options& o, const Plan& p, Session& s) {
  Station obs;
  obs.name = "observer_web";
  obs.args = {"--observe", "--domain", std::to_string(s.domain), "--name", "observer-web", "--view", "plain",
              "--stats-json", (p.dir / (obs.name + ".json")).string()};
  add_web_args(o, p, obs);
  start_station(obs, p.ve_station, p.dir);
  s.observers.push_back(std::move(obs));
  std::ostream& out = o.json ? std::cerr : std::cout;
  for (std::vector<Station>* group : {&s.stations, &s.observers})
    for (Station& st : *group) {
      const fs::path file = p.dir / (st.name + ".url");
      std::string url;
      const auto ready = core::wait_until(
          [&] { return (std::ifstream(file) >> url) && url.rfind("http://", 0) == 0; }, std::chrono::seconds(10),
          &*st.child, std::chrono::milliseconds(20));
      if (ready != core::WaitResult::ready)
        throw telementor::RunError("pair: " + st.name + " wrote no web URL to " + file.string() + "; its output:\n" +
                                   st.child->output(2000));
      // http://127.0.0.1:PORT/[?token=T]
      const std::string host_port = url.substr(7, url.find('/', 7) - 7);
      std::replace(st.args.begin(), st.args.end(), std::string("127.0.0.1:0"), host_port);
      if (const auto t = url.find("?token="); t != std::string::npos)
        for (const std::string& a : {std::string("--web-token"), url.substr(t + 7)}) st.args.push_back(a);
      out << "pair: web " << (st.name == "observer_web" ? "observer" : st.name.substr(0, st.name.find('_'))) << " "
          << url << std::endl;
    }
}

int run(const Options& o) {
  const Plan plan = plan_session(o);
  Session session = start_session(o, plan);
  if (!o.json) announce(o, plan, session);
  if (o.web) start_web(o, plan, session);
  supervise(o, plan, session);
  stop_session(session);
  const Results results = collect(o, plan, session);
  std::string plotted;
  if (!o.out_dir.empty() && results.figures)
    plotted = write_report(plan.dir, site_logs(plan, "mentor", results.mentor), site_logs(plan, "trainee", results.trainee),
                           *results.figures, settings_of(o, plan));
  // A session whose link was not up is not a result: say why, print no numbers.
  if (results.figures)
    if (const std::string why = untrusted_because(*results.figures); !why.empty())
      throw telementor::RunError(why + " (logs in " + plan.dir.string() + ")");
  if (o.json) print_json(o, plan, session, results);
  else print_text(results);
  // Whether these timing figures can mean anything here: said when the host cannot hold the rate
  // (under --json it is each site's servo.host.verdict; stdout stays one JSON object).
  if (!o.json)
    for (const nlohmann::json* site : {&results.mentor, &results.trainee})
      if (const std::string line = host_cannot_line(*site); !line.empty()) std::cout << line << "\n";
  if (!o.json && !plotted.empty())
    std::cout << "report: " << (plan.dir / "report.md").string() << "; " << plotted << "\n";
  return 0;
}

const bool registered = register_command({"pair", "run a mentor and a trainee hrtc on 127.0.0.1 and report tracking and timing",
                                          [](CLI::App& sub) -> Runner {
  auto o = std::make_shared<Options>();
  sub.add_option("--delay", o->delay, "one-way delay added on each site's egress (e.g. 50ms)");
  sub.add_option("--jitter", o->jitter, "delay jitter (e.g. 10ms)");
  sub.add_option("--loss", o->loss, "random loss on each direction (e.g. 1%)");
  sub.add_option("--netem", o->netem, "full tc-netem profile for both directions (overrides delay/jitter/loss)");
  sub.add_option("--predictor", o->predictor, "receive-side predictor: " + predictor::method_names(" | "));
  sub.add_option("--duration", o->duration, "session length (e.g. 20s)");
  sub.add_option("--skip", o->skip, "initial time left out of the RMSE (handshake, ramp-up)");
  sub.add_option("--script", o->script, "mentor's script: letters | via_points | csv (csv needs --mentor-set hand.csv=FILE)");
  sub.add_option("--text", o->text, "letters the mentor writes (default: the config's hand.text)");
  sub.add_option("--mentor-set", o->mentor_sets, "extra --set key=value for the mentor");
  sub.add_option("--trainee-set", o->trainee_sets, "extra --set key=value for the trainee");
  sub.add_option("--mentor-config", o->mentor_config, "mentor YAML (default configs/mentor.yaml)");
  sub.add_option("--trainee-config", o->trainee_config, "trainee YAML (default configs/trainee.yaml)");
  sub.add_option("--configs", o->configs, "directory with mentor.yaml, trainee.yaml and netem/ (default: $TELEMENTOR_CONFIGS, "
                                          "share/telementor/configs beside the binary, the build's source tree, ./configs)");
  sub.add_option("--hrtc", o->hrtc, "the hrtc executable (default: next to this one, then PATH)");
  sub.add_option("--out,--out-dir", o->out_dir,
                 "keep logs and stats here and write report.md with its pictures (default: logs in a new temporary "
                 "directory, no report)");
  sub.add_flag("--solo", o->solo, "start both sites without a link (process and timing check only)");
  sub.add_flag("--json", o->json, "print one JSON object instead of text");
  sub.add_flag("--no-ve", o->no_ve, "no VE stations (the hrtcs open no VE channel)");
  sub.add_option("--key-file", o->key_file, "session key for both sites (default: a fresh one in the run directory)");
  sub.add_flag("--no-auth", o->no_auth, "unauthenticated haptic link (network.authenticate=false; trusted nets only)");
  sub.add_option("--observers", o->observers, "observer stations that join the session and record it (0..14)");
  sub.add_option("--observers-after", o->observers_after, "observers join this long after the start (e.g. 1s)");
  sub.add_option("--domain", o->domain, "DDS domain id for the VE stations (default: a free one in 1..100)");
  sub.add_flag("--web", o->web, "each VE station and one observer serve the page on loopback; URLs printed");
  sub.add_option("--ve-station", o->ve_station, "the ve_station executable (default: next to this one, then PATH)");
  sub.footer("Example:\n  telementor pair --delay 50ms --jitter 10ms --loss 1% --duration 20s --out /tmp/session\n"
             "A session whose haptic link was up for less than 90% of the scored time at either site exits 1 "
             "without figures.\nExit codes: 0 ok, 1 run-time failure, 2 bad usage or input.");
  return [o] { return run(*o); };
}});

}  // namespace

// --configs, else hrtc's own lookup ($TELEMENTOR_CONFIGS, the install or build tree, ./configs).
fs::path find_configs(const std::string& given) {
  if (!given.empty()) {
    if (!fs::exists(fs::path(given) / "mentor.yaml")) throw telementor::UsageError("--configs: no mentor.yaml in " + given);
    return given;
  }
  if (const std::optional<fs::path> dir = hrtc::find_configs_dir()) return *dir;
  throw telementor::UsageError("cannot find configs/mentor.yaml: give --configs DIR or set TELEMENTOR_CONFIGS");
}
}  // namespace telementor::cli
