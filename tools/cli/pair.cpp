// telementor pair: a mentor and a trainee hrtc process on 127.0.0.1, a scripted session
// between them over an emulated network, then the trainee's tracking RMSE against the
// mentor (per axis, on the common timeline), both directions' link counters and both
// servo threads' timing.
//
//   telementor pair --delay 50ms --jitter 10ms --loss 1% --predictor adaptive --duration 20s
//   telementor pair --netem "delay 30ms 5ms loss gemodel 1% 30%" --json
//   telementor pair --observers 2 --observers-after 1s --duration 10s   # + VE stations, observers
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

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"
#include "telementor/security/key_file.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/predictor/csv.hpp"

extern char** environ;

namespace telementor::cli {
namespace {

namespace fs = std::filesystem;

// A duration flag, by the one rule (core/duration.hpp: a unit is required), in seconds.
double parse_duration_s(const std::string& text, const char* flag) {
  std::string why;
  const std::optional<core::Nanos> d = core::parse_duration(text, {}, &why);
  if (!d) throw telementor::UsageError(std::string(flag) + ": " + why);
  return core::to_seconds(*d);
}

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

// A UDP port on 127.0.0.1 that was free a moment ago (the kernel picks it).
std::uint16_t free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) throw telementor::IoError("pair: socket() failed", std::error_code(errno, std::system_category()));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    ::close(fd);
    throw telementor::IoError("pair: cannot get a free UDP port");
  }
  ::close(fd);
  return ntohs(a.sin_port);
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

bool udp_port_free(std::uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

// A DDS domain no other session on this host is using: RTPS puts participant p of domain d
// on unicast port 7400 + 250·d + 10 + 2·p, so a domain whose first participants' ports
// are free has nobody in it. Domains 1..100 keep those ports below the kernel's ephemeral
// range, where the hrtcs' and DDS's own sockets land.
int choose_dds_domain() {
  std::random_device rd;
  const int start = static_cast<int>(rd() % 100);
  for (int i = 0; i < 100; ++i) {
    const int d = 1 + (start + i) % 100;
    bool free = true;
    for (int p = 0; p < 4 && free; ++p) free = udp_port_free(static_cast<std::uint16_t>(7400 + 250 * d + 10 + 2 * p));
    if (free) return d;
  }
  throw telementor::RunError("pair: every DDS domain 1..100 seems busy; give --domain N");
}

fs::path find_configs(const std::string& given) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("TELEMENTOR_CONFIGS")) return env;
  for (const fs::path& p : {fs::current_path() / "configs", self_dir() / ".." / ".." / "configs",
                            self_dir() / ".." / "share" / "telementor" / "configs"})
    if (fs::exists(p / "mentor.yaml")) return fs::weakly_canonical(p);
  throw telementor::UsageError("cannot find configs/mentor.yaml: give --configs DIR or set TELEMENTOR_CONFIGS");
}

struct Child {
  std::string name;
  pid_t pid = -1;
  int status = 0;
  bool exited = false;
};

Child spawn(const std::string& name, const fs::path& exe, const std::vector<std::string>& args, const fs::path& out) {
  std::vector<std::string> argv_s{exe.string()};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  // Nothing reads our terminal: a VE station would take its lines as HRTC commands.
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  // The child must see SIGINT/SIGTERM even if our caller blocked them.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
  Child c;
  c.name = name;
  const int rc = posix_spawnp(&c.pid, argv[0], &fa, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) throw telementor::IoError("pair: cannot start " + exe.string() + ": " + std::strerror(rc));
  return c;
}

// Waits up to `timeout` for the child; true if it exited.
bool wait_for(Child& c, std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!c.exited) {
    const pid_t r = ::waitpid(c.pid, &c.status, WNOHANG);
    if (r == c.pid) {
      c.exited = true;
      break;
    }
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

std::string tail_of(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  const std::string t = s.str();
  return t.size() > 2000 ? t.substr(t.size() - 2000) : t;
}

nlohmann::json read_json(const fs::path& p, const Child& c, const fs::path& out) {
  std::ifstream in(p);
  if (!in) throw telementor::RunError("pair: " + c.name + " wrote no stats (" + p.string() + "); its output:\n" + tail_of(out));
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw telementor::RunError("pair: " + c.name + " stats " + p.string() + " are not JSON: " + e.what());
  }
}

std::string fmt(double v, int prec = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

// Waits for `file` to hold a port number written by `c`; fails if it exits first.
std::uint16_t wait_port_file(const fs::path& file, Child& c, const fs::path& out, std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    std::ifstream in(file);
    long port = 0;
    if (in >> port && port > 0 && port < 65536) return static_cast<std::uint16_t>(port);
    if (wait_for(c, std::chrono::milliseconds(0)))
      throw telementor::RunError("pair: " + c.name + " exited before its VE channel was up; its output:\n" + tail_of(out));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  throw telementor::RunError("pair: " + c.name + " did not report its VE port in " + file.string());
}

// A VE station or observer that pair keeps running for the whole session.
struct Station {
  Child child;
  std::string name;  // file stem in the out dir
  std::vector<std::string> args;
  int restarts = 0;
  fs::path out;
};

void write_pid(const fs::path& dir, const Station& s) {
  std::ofstream(dir / (s.name + ".pid.tmp")) << s.child.pid << "\n";
  fs::rename(dir / (s.name + ".pid.tmp"), dir / (s.name + ".pid"));
}

void start_station(Station& s, const fs::path& exe, const fs::path& dir) {
  s.out = dir / (s.name + (s.restarts == 0 ? std::string() : ".r" + std::to_string(s.restarts)) + ".out");
  s.child = spawn(s.name, exe, s.args, s.out);
  write_pid(dir, s);
}

// What a station's --stats-json says, trimmed to the report's shape.
nlohmann::json station_report(const Station& s, const fs::path& dir) {
  nlohmann::json j;
  j["name"] = s.name;
  j["restarts"] = s.restarts;
  std::ifstream in(dir / (s.name + ".json"));
  if (!in) throw telementor::RunError("pair: " + s.name + " wrote no stats; its output:\n" + tail_of(s.out));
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

struct Options {
  std::string delay = "0ms", jitter = "0ms", loss = "0%", netem, predictor = "adaptive", duration = "20s",
              script = "letters", text, skip = "2s", hrtc, configs, out_dir, mentor_config, trainee_config;
  std::vector<std::string> mentor_sets, trainee_sets;
  bool json = false;
  bool solo = false;
  bool no_ve = false;
  bool no_auth = false;
  std::string key_file;
  int observers = 0;
  int domain = -1;
  std::string observers_after = "0s", ve_station;
};

int run(const Options& o) {
  const double delay_s = parse_duration_s(o.delay, "--delay");
  const double jitter_s = parse_duration_s(o.jitter, "--jitter");
  const double loss_pct = parse_percent(o.loss, "--loss");
  const double duration_s = parse_duration_s(o.duration, "--duration");
  const double skip_s = parse_duration_s(o.skip, "--skip");
  if (duration_s <= skip_s) throw telementor::UsageError("--duration must be longer than --skip (" + o.skip + ")");
  const double observers_after_s = parse_duration_s(o.observers_after, "--observers-after");
  if (o.observers < 0 || o.observers > 14) throw telementor::UsageError("--observers: expected 0..14 (16 participants per domain)");
  if (o.no_ve && o.observers > 0) throw telementor::UsageError("--observers needs the VE stations (drop --no-ve)");
  if (o.domain != -1 && (o.domain < 0 || o.domain > 232)) throw telementor::UsageError("--domain: expected 0..232");
  if (observers_after_s >= duration_s && o.observers > 0) throw telementor::UsageError("--observers-after must be shorter than --duration");
  std::string netem = o.netem;
  if (netem.empty()) {
    if (delay_s > 0.0 || jitter_s > 0.0) netem = "delay " + ms_text(delay_s) + (jitter_s > 0.0 ? " " + ms_text(jitter_s) : "");
    if (loss_pct > 0.0) netem += (netem.empty() ? "" : " ") + std::string("loss random ") + fmt(loss_pct, 4) + "%";
  }
  const fs::path hrtc = find_hrtc(o.hrtc);
  const fs::path configs = find_configs(o.configs);
  const fs::path mentor_cfg = o.mentor_config.empty() ? configs / "mentor.yaml" : fs::path(o.mentor_config);
  const fs::path trainee_cfg = o.trainee_config.empty() ? configs / "trainee.yaml" : fs::path(o.trainee_config);
  fs::path ve_exe;
  if (!o.no_ve) {
    ve_exe = find_ve_station(o.ve_station);
    if (ve_exe.empty() && (o.observers > 0 || !o.ve_station.empty()))
      throw telementor::UsageError("cannot find ve_station: give --ve-station FILE or set TELEMENTOR_VE_STATION");
    if (ve_exe.empty()) std::cerr << "pair: no ve_station found; running without VE stations (as --no-ve)\n";
  }
  const bool with_ve = !ve_exe.empty();

  fs::path dir = o.out_dir;
  if (dir.empty()) {
    std::string tmpl = (fs::temp_directory_path() / "telementor-pair-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw telementor::IoError("pair: cannot make a temporary directory", std::error_code(errno, std::system_category()));
    dir = tmpl;
  } else {
    fs::create_directories(dir);
  }
  const std::uint16_t pm = free_udp_port();
  std::uint16_t pt = free_udp_port();
  while (pt == pm) pt = free_udp_port();
  const std::string am = "127.0.0.1:" + std::to_string(pm), at = "127.0.0.1:" + std::to_string(pt);

  // One key and session id for both sites, new each run: datagrams recorded in an earlier
  // run can never be replayed into this one (docs/security.md, "Sequence numbers across restarts").
  std::vector<std::string> auth_args;
  if (o.no_auth && !o.key_file.empty()) throw telementor::UsageError("--key-file and --no-auth contradict each other");
  if (o.no_auth) {
    auth_args = {"--set", "network.authenticate=false"};
  } else {
    fs::path key = o.key_file;
    if (key.empty()) {
      key = dir / "session.key";
      security::write_key_file(key, security::SessionKey::generate(), /*overwrite=*/true);
    }
    std::random_device rd;
    const std::uint32_t session_id = static_cast<std::uint32_t>(rd());
    auth_args = {"--key-file", fs::absolute(key).string(), "--set", "network.authenticate=true",
                 "--set", "network.session_id=" + std::to_string(session_id)};
  }

  auto args = [&](const fs::path& cfg, const std::string& local, const std::string& peer, const std::string& who,
                  const std::vector<std::string>& sets) {
    std::vector<std::string> a{"--config", cfg.string(), "--local", local, "--peer", peer, "--predictor", o.predictor,
                               "--position-log", (dir / (who + ".csv")).string(), "--stats-json",
                               (dir / (who + ".json")).string(), "--duration", "0s"};
    if (!netem.empty()) a.insert(a.end(), {"--netem", netem});
    if (o.solo) a.emplace_back("--solo");
    a.insert(a.end(), auth_args.begin(), auth_args.end());
    if (with_ve) a.insert(a.end(), {"--ve-listen", "127.0.0.1:0", "--ve-port-file", (dir / (who + ".ve_port")).string()});
    else a.insert(a.end(), {"--set", "network.ve_listen=\"\""});
    for (const std::string& s : sets) a.insert(a.end(), {"--set", s});
    return a;
  };
  std::vector<std::string> mentor_args = args(mentor_cfg, am, at, "mentor", o.mentor_sets);
  mentor_args.insert(mentor_args.end(), {"--script", o.script});
  if (!o.text.empty()) mentor_args.insert(mentor_args.end(), {"--text", o.text});

  Child mentor = spawn("mentor", hrtc, mentor_args, dir / "mentor.out");
  Child trainee = spawn("trainee", hrtc, args(trainee_cfg, at, am, "trainee", o.trainee_sets), dir / "trainee.out");

  // VE stations, one per hrtc, on this session's own DDS domain; observers join later.
  std::vector<Station> stations, observers;
  const int domain = with_ve ? (o.domain >= 0 ? o.domain : choose_dds_domain()) : -1;
  auto stop_all = [&] {
    for (std::vector<Station>* list : {&observers, &stations})
      for (Station& s : *list)
        if (!s.child.exited) ::kill(s.child.pid, SIGTERM);
    for (Child* c : {&mentor, &trainee})
      if (!c->exited) ::kill(c->pid, SIGTERM);
  };
  try {
    if (with_ve) {
      for (Child* c : {&mentor, &trainee}) {
        const std::uint16_t port = wait_port_file(dir / (c->name + ".ve_port"), *c, dir / (c->name + ".out"),
                                                  std::chrono::seconds(10));
        Station s;
        s.name = c->name + "_ve";
        s.args = {"--hrtc", "127.0.0.1:" + std::to_string(port), "--domain", std::to_string(domain), "--role", c->name,
                  "--name", c->name + "-ve", "--view", "plain", "--stats-json", (dir / (s.name + ".json")).string()};
        start_station(s, ve_exe, dir);
        stations.push_back(std::move(s));
      }
    }
  } catch (...) {
    stop_all();
    throw;
  }
  if (!o.json)
    std::cout << "pair: mentor " << am << " <-> trainee " << at << (netem.empty() ? "" : ", netem \"" + netem + "\"")
              << ", predictor " << o.predictor << ", " << fmt(duration_s, 1) << " s"
              << (with_ve ? ", VE stations on DDS domain " + std::to_string(domain) +
                                (o.observers > 0 ? " + " + std::to_string(o.observers) + " observer(s)" : "")
                          : std::string())
              << " (logs in " << dir.string() << ")" << std::endl;

  // Run the session; a child that dies early ends it.
  const auto begin = std::chrono::steady_clock::now();
  auto after = [&](double s) {
    return begin + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
  };
  const auto until = after(duration_s);
  constexpr int kMaxRestarts = 10;
  while (std::chrono::steady_clock::now() < until) {
    if (wait_for(mentor, std::chrono::milliseconds(0)) || wait_for(trainee, std::chrono::milliseconds(0))) break;
    if (with_ve && observers.size() < static_cast<std::size_t>(o.observers) &&
        std::chrono::steady_clock::now() >= after(observers_after_s)) {
      for (int k = 0; k < o.observers; ++k) {
        Station s;
        s.name = "observer" + std::to_string(k);
        s.args = {"--observe", "--domain", std::to_string(domain), "--name", "observer-" + std::to_string(k),
                  "--record", (dir / (s.name + ".csv")).string(), "--view", "plain", "--stats-json",
                  (dir / (s.name + ".json")).string()};
        start_station(s, ve_exe, dir);
        observers.push_back(std::move(s));
      }
    }
    // A station that died is started again: the session goes on, its hrtc takes the reconnect.
    for (std::vector<Station>* list : {&stations, &observers})
      for (Station& s : *list)
        if (wait_for(s.child, std::chrono::milliseconds(0)) && s.restarts < kMaxRestarts) {
          ++s.restarts;
          if (!o.json) std::cerr << "pair: " << s.name << " exited (status " << s.child.status << "); restarting\n";
          start_station(s, ve_exe, dir);
        }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  bool killed = false;
  // Stations first, so they leave the session cleanly while their hrtcs are still up.
  for (std::vector<Station>* list : {&observers, &stations})
    for (Station& s : *list)
      if (!s.child.exited) ::kill(s.child.pid, SIGTERM);
  for (std::vector<Station>* list : {&observers, &stations})
    for (Station& s : *list)
      if (!wait_for(s.child, std::chrono::seconds(5))) {
        ::kill(s.child.pid, SIGKILL);
        (void)wait_for(s.child, std::chrono::seconds(5));
      }
  for (Child* c : {&mentor, &trainee}) {
    if (!c->exited) ::kill(c->pid, SIGTERM);
  }
  for (Child* c : {&mentor, &trainee}) {
    if (!wait_for(*c, std::chrono::seconds(5))) {
      ::kill(c->pid, SIGKILL);
      (void)wait_for(*c, std::chrono::seconds(5));
      killed = true;
    }
  }
  for (Child* c : {&mentor, &trainee}) {
    const bool ok = c->exited && WIFEXITED(c->status) && WEXITSTATUS(c->status) == 0;
    if (!ok)
      throw telementor::RunError("pair: " + c->name + " did not stop cleanly (" +
                               (killed ? std::string("killed after SIGTERM timeout") : "status " + std::to_string(c->status)) +
                               "); its output:\n" + tail_of(dir / (c->name + ".out")));
  }

  for (std::vector<Station>* list : {&stations, &observers})
    for (const Station& s : *list) {
      const bool ok = s.child.exited && WIFEXITED(s.child.status) && WEXITSTATUS(s.child.status) == 0;
      if (!ok)
        throw telementor::RunError("pair: " + s.name + " did not stop cleanly (status " + std::to_string(s.child.status) +
                                 "); its output:\n" + tail_of(s.out));
    }
  nlohmann::json jstations = nlohmann::json::array(), jobservers = nlohmann::json::array();
  for (const Station& s : stations) jstations.push_back(station_report(s, dir));
  for (const Station& s : observers) jobservers.push_back(station_report(s, dir));

  const nlohmann::json jm = read_json(dir / "mentor.json", mentor, dir / "mentor.out");
  const nlohmann::json jt = read_json(dir / "trainee.json", trainee, dir / "trainee.out");
  const predictor::PositionTrack track_m = predictor::read_position_csv(dir / "mentor.csv");
  const predictor::PositionTrack track_t = predictor::read_position_csv(dir / "trainee.csv");
  const hrtc::TrackingResult r = hrtc::tracking_rmse(track_m, track_t, skip_s);

  if (o.json) {
    nlohmann::json out;
    out["tracking_rmse_mm"] = {{"x", r.rmse_mm.x()}, {"y", r.rmse_mm.y()}, {"z", r.rmse_mm.z()}};
    out["samples"] = r.samples;
    out["window_s"] = r.to_s - r.from_s;
    out["predictor"] = o.predictor;
    out["netem"] = netem;
    out["duration_s"] = duration_s;
    out["logs"] = dir.string();
    out["mentor"] = jm;
    out["trainee"] = jt;
    if (with_ve) {
      out["dds_domain"] = domain;
      out["stations"] = jstations;
      out["observers"] = jobservers;
    }
    std::cout << out.dump() << std::endl;
    return 0;
  }
  std::cout << "tracking RMSE trainee vs mentor (mm, " << r.samples << " samples over " << fmt(r.to_s - r.from_s, 1)
            << " s): x " << fmt(r.rmse_mm.x()) << "  y " << fmt(r.rmse_mm.y()) << "  z " << fmt(r.rmse_mm.z()) << "\n";
  for (const auto* j : {&jm, &jt}) {
    const nlohmann::json& s = (*j)["servo"];
    const nlohmann::json& l = (*j)["link"];
    std::cout << (*j)["name"].get<std::string>() << ": servo period p50 " << s["period_us"]["p50"] << " us, p99 "
              << s["period_us"]["p99"] << ", p99.9 " << s["period_us"]["p999"] << ", max " << s["period_us"]["max"]
              << "; compute p99 " << s["compute_us"]["p99"] << " us; overruns " << s["overruns"] << "\n"
              << "  link (received from the peer): received " << l["received"] << ", lost " << l["lost"] << ", late "
              << l["late"] << ", duplicates " << l["duplicates"] << ", held " << l["held"] << "; sent " << l["sent"]
              << "; delay " << l["delay_ms"] << " ms\n"
              << "  " << security_line(*j) << "\n";
  }
  for (const nlohmann::json* list : {&jstations, &jobservers})
    for (const nlohmann::json& s : *list) {
      const nlohmann::json& lat = s["dds_latency_ms"];
      std::cout << s["name"].get<std::string>() << ": poses received mentor " << s["poses_received"]["mentor"]
                << ", trainee " << s["poses_received"]["trainee"] << "; DDS latency p50 " << fmt(lat["p50"].get<double>())
                << " ms, p99 " << fmt(lat["p99"].get<double>()) << " ms, max " << fmt(lat["max"].get<double>()) << " ms"
                << (s["restarts"].get<int>() > 0 ? "; restarted " + std::to_string(s["restarts"].get<int>()) + "x" : "")
                << "\n";
    }
  return 0;
}

const bool registered = register_command({"pair", "run a mentor and a trainee hrtc on 127.0.0.1 and report tracking and timing",
                                          [](CLI::App& sub) -> Runner {
  auto o = std::make_shared<Options>();
  sub.add_option("--delay", o->delay, "one-way delay added on each site's egress (e.g. 50ms)");
  sub.add_option("--jitter", o->jitter, "delay jitter (e.g. 10ms)");
  sub.add_option("--loss", o->loss, "random loss on each direction (e.g. 1%)");
  sub.add_option("--netem", o->netem, "full tc-netem profile for both directions (overrides delay/jitter/loss)");
  sub.add_option("--predictor", o->predictor, "receive-side predictor: none | first-order | kf4 | adaptive | auto");
  sub.add_option("--duration", o->duration, "session length (e.g. 20s)");
  sub.add_option("--skip", o->skip, "initial time left out of the RMSE (handshake, ramp-up)");
  sub.add_option("--script", o->script, "mentor's script: letters | via_points | csv");
  sub.add_option("--text", o->text, "letters the mentor writes");
  sub.add_option("--mentor-set", o->mentor_sets, "extra --set key=value for the mentor");
  sub.add_option("--trainee-set", o->trainee_sets, "extra --set key=value for the trainee");
  sub.add_option("--mentor-config", o->mentor_config, "mentor YAML (default configs/mentor.yaml)");
  sub.add_option("--trainee-config", o->trainee_config, "trainee YAML (default configs/trainee.yaml)");
  sub.add_option("--configs", o->configs, "directory with mentor.yaml, trainee.yaml and netem/");
  sub.add_option("--hrtc", o->hrtc, "the hrtc executable (default: next to this one, then PATH)");
  sub.add_option("--out-dir", o->out_dir, "keep logs and stats here (default: a new temporary directory)");
  sub.add_flag("--solo", o->solo, "start both sites without a link (process and timing check only)");
  sub.add_flag("--json", o->json, "print one JSON object instead of text");
  sub.add_flag("--no-ve", o->no_ve, "no VE stations (the hrtcs open no VE channel)");
  sub.add_option("--key-file", o->key_file, "session key for both sites (default: a fresh one in the run directory)");
  sub.add_flag("--no-auth", o->no_auth, "unauthenticated haptic link (network.authenticate=false; trusted nets only)");
  sub.add_option("--observers", o->observers, "observer stations that join the session and record it (0..14)");
  sub.add_option("--observers-after", o->observers_after, "observers join this long after the start (e.g. 1s)");
  sub.add_option("--domain", o->domain, "DDS domain id for the VE stations (default: a free one in 1..100)");
  sub.add_option("--ve-station", o->ve_station, "the ve_station executable (default: next to this one, then PATH)");
  return [o] { return run(*o); };
}});

}  // namespace
}  // namespace telementor::cli
