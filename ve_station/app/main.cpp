// ve_station: a VE station (Appendix C.2) or a session observer.
//   ve_station --hrtc 127.0.0.1:PORT --domain N --role mentor|trainee [--record FILE.csv]
//   ve_station --observe --domain N [--record FILE.csv] [--stats] [--stats-json FILE]
//   either with --web ADDR:PORT: the page in a browser (docs/ve_station.md, docs/security.md)
// Commands for the HRTC are read from stdin, one per line: start | stop |
// predictor NAME | gains KP KD.
#include "telementor/core/command_line.hpp"
#include "telementor/error.hpp"
#include <telementor/core/duration.hpp>
#include <telementor/ve_station/pose_recorder.hpp>
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_client.hpp>
#include <telementor/ve_station/ve_station.hpp>
#include <telementor/ve_station/web_station.hpp>
#include "telementor/security/key_file.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <poll.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

namespace tv = telementor::ve_station;
namespace tl = telementor::ve_link;

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

std::mutex g_out_mutex;
std::string g_status = "type help for the commands";
// The terminal's width now (a resize is followed at the next redraw): the tty's, else
// $COLUMNS, else 80.
int terminal_columns() {
  winsize ws{};
  if (::ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0) return ws.ws_col;
  if (const char* c = std::getenv("COLUMNS")) {
    const int n = std::atoi(c);
    if (n > 0) return n;
  }
  return 80;
}  // the view's status line (under g_out_mutex)
bool g_ansi = false;

// Replies go where the user looks: the status line under the ANSI view (redrawn with it), or
// a line of their own on stdout with the plain view.
void say(const std::string& text) {
  std::lock_guard lock(g_out_mutex);
  g_status = text;
  if (!g_ansi) std::fprintf(stdout, "status: %s\n", text.c_str());
}

constexpr const char* kCommandHelp =
    "commands: start | stop (mentoring) | predictor NAME (none, first-order, kf4, adaptive, auto) | "
    "gains KP KD (N/mm, N*s/mm) | help";

// Reads HRTC commands from stdin without blocking shutdown (poll with a timeout).
void stdin_commands(tv::VeStation& station) {
  std::string pending;
  char buf[512];
  while (!g_stop) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    const int r = ::poll(&p, 1, 100);
    if (r <= 0) continue;
    const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) return;  // EOF or closed: no more commands
    pending.append(buf, static_cast<std::size_t>(n));
    for (auto pos = pending.find('\n'); pos != std::string::npos; pos = pending.find('\n')) {
      std::string line = pending.substr(0, pos);
      pending.erase(0, pos + 1);
      if (line.empty()) continue;
      if (line == "help" || line == "?") {
        say(kCommandHelp);
        continue;
      }
      const auto err = station.submit(line, [](const std::string& result) { say("command " + result); });
      if (!err.empty()) say("command refused: " + err);
    }
  }
}

void print_stats(const tv::VeStation& station) {
  const auto lat = station.view().latency_report();
  const auto rates = station.view().mean_rates_hz();
  std::printf("DDS pose latency (source publish -> this station's take), per remote station:\n");
  for (const auto& [id, entry] : lat) {
    const auto& [role, s] = entry;
    const auto r = rates.count(id) ? rates.at(id) : 0.0;
    std::printf("  %-8s %llu  n=%llu  rate=%.1f Hz  p50=%.3f ms  p99=%.3f ms  max=%.3f ms\n",
                std::string(telementor::core::to_string(tl::from_proto(role))).c_str(), static_cast<unsigned long long>(id),
                static_cast<unsigned long long>(s.count), r, telementor::core::to_ms(s.p50),
                telementor::core::to_ms(s.p99), telementor::core::to_ms(s.max));
  }
  const auto first = station.first_session_after_ns();
  if (first >= 0)
    std::printf("  first session entry from another station %.1f ms after start\n", static_cast<double>(first) * 1e-6);
  else
    std::printf("  no session entry from another station received\n");
  if (const auto fp = station.first_pose_after_ns(); fp >= 0)
    std::printf("  first pose from another station %.1f ms after start\n", static_cast<double>(fp) * 1e-6);
  const auto b = station.bus_stats();
  std::printf("  poses received %llu, published %llu, bad samples %llu\n",
              static_cast<unsigned long long>(b.poses_received), static_cast<unsigned long long>(b.poses_published),
              static_cast<unsigned long long>(b.bad_samples));
  std::fflush(stdout);
}

nlohmann::json json_latency(const telementor::core::DurationSummary& s) {
  namespace tc = telementor::core;
  return {{"count", s.count}, {"p50", tc::to_ms(s.p50)}, {"p99", tc::to_ms(s.p99)}, {"max", tc::to_ms(s.max)}};
}

// The exit report as one JSON object, for telementor pair and scripts:
// {"role","name","station_id","domain","poses_received":{"mentor":N,"trainee":N},
//  "dds_latency_ms":{"count","p50","p99","max"} (all remote poses), "by_role":{role: same},
//  "stations":[{"station_id","role","rate_hz","latency_ms"}], "first_session_ms",
//  "first_pose_ms" (-1 = never), "poses_published", "bad_samples", "hrtc":{link counters}}
bool write_stats_json(const tv::VeStation& station, const std::string& path) {
  const auto by_role = station.view().latency_by_role();
  const auto rates = station.view().mean_rates_hz();
  const auto summary_of = [&](telementor::proto::VeRole r) {
    const auto it = by_role.find(r);
    return it == by_role.end() ? telementor::core::DurationSummary{} : it->second;
  };
  const auto& cfg = station.config();
  nlohmann::json j;
  j["role"] = cfg.observe ? std::string("observer") : std::string(telementor::core::to_string(cfg.role));
  j["name"] = cfg.name;
  j["station_id"] = station.station_id();
  j["domain"] = cfg.bus.domain_id;
  j["poses_received"] = {{"mentor", summary_of(telementor::proto::VE_ROLE_MENTOR).count},
                         {"trainee", summary_of(telementor::proto::VE_ROLE_TRAINEE).count}};
  j["dds_latency_ms"] = json_latency(summary_of(telementor::proto::VE_ROLE_UNSPECIFIED));
  j["by_role"] = nlohmann::json::object();
  for (const auto& [role, summary] : by_role)
    if (role != telementor::proto::VE_ROLE_UNSPECIFIED)
      j["by_role"][std::string(telementor::core::to_string(tl::from_proto(role)))] = json_latency(summary);
  j["stations"] = nlohmann::json::array();
  for (const auto& [id, entry] : station.view().latency_report()) {
    const auto r = rates.find(id);
    j["stations"].push_back({{"station_id", id},
                             {"role", std::string(telementor::core::to_string(tl::from_proto(entry.first)))},
                             {"rate_hz", r == rates.end() ? 0.0 : r->second},
                             {"latency_ms", json_latency(entry.second)}});
  }
  const auto ms = [](std::int64_t ns) { return ns < 0 ? -1.0 : static_cast<double>(ns) * 1e-6; };
  j["first_session_ms"] = ms(station.first_session_after_ns());
  j["first_pose_ms"] = ms(station.first_pose_after_ns());
  const auto b = station.bus_stats();
  j["poses_published"] = b.poses_published;
  j["bad_samples"] = b.bad_samples;
  if (!cfg.observe) {
    const auto h = station.hrtc_link_stats();
    j["hrtc"] = {{"connections", h.connections},       {"disconnects", h.disconnects},
                 {"status_received", h.status_received}, {"commands_sent", h.commands_sent},
                 {"replies_received", h.replies_received}, {"protocol_errors", h.protocol_errors}};
  }
  std::ofstream out(path);
  out << j.dump() << "\n";
  return static_cast<bool>(out);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"telementor VE station: talks TCP to its HRTC, shares the scene over Fast DDS"};
  std::string hrtc;
  std::string role;  // required with --hrtc: a station that silently ran as the mentor misled users
  std::string view_mode = "auto";
  double refresh_hz = 4.0;
  std::string duration = "0s";
  bool stats = false;
  std::string stats_json;
  tv::VeStationConfig cfg;
  app.add_option("--hrtc", hrtc, "HRTC address HOST:PORT (IPv4 literal or name)");
  app.add_option("--domain", cfg.bus.domain_id, "DDS domain id, one per session (0..232)")->required();
  app.add_option("--role", role, "mentor | trainee: the site of the hrtc it connects to (required with --hrtc)")->check(CLI::IsMember({"mentor", "trainee"}));
  std::string key_file;
  app.add_option("--key-file", key_file,
                 "the hrtc's network.ve_token_file, or its session key (network.key_file): mode 0600; required with --hrtc");
  app.add_flag("--observe", cfg.observe, "observer: no HRTC, watch the session");
  app.add_option("--record", cfg.record_path, "write every received pose to this CSV");
  app.add_option("--name", cfg.name, "station name shown to the others");
  app.add_option("--dds-profile", cfg.bus.profile_file, "Fast DDS XML profile (default configs/dds_profile.xml)");
  app.add_option("--dds-profile-name", cfg.bus.profile_name, "participant profile in that file");
  app.add_option("--view", view_mode, "auto (ANSI on a TTY, lines otherwise) | ansi | plain | none")
      ->check(CLI::IsMember({"auto", "ansi", "plain", "none"}));
  app.add_option("--refresh-hz", refresh_hz, "view refresh rate")->check(CLI::Range(0.1, 30.0));
  app.add_option("--duration", duration, "exit after this long, e.g. 10s (0s = until SIGINT/SIGTERM)")
      ->capture_default_str();
  std::string alone_for = "10s";
  app.add_option("--alone-timeout", alone_for,
                 "observer: exit 1 (and say so) after this long with no other participant on the domain (0s = wait forever)")
      ->capture_default_str();
  app.add_flag("--stats", stats, "print DDS latency (p50/p99) and receive rates per station at exit");
  app.add_option("--stats-json", stats_json, "write the exit report (receive counts, DDS latency) as JSON here");
  tv::WebOptions web;
  app.add_option("--web", web.listen, "serve the page here, ADDR:PORT (loopback unless --web-allow; port 0 = free)");
  app.add_option("--web-allow", web.allow, "peers besides loopback that may open the page (IP or NET/n), repeatable");
  app.add_option("--web-root", web.root, "the page's files (default: the build tree's copy)");
  app.add_option("--web-hz", web.frame_rate_hz, "frames pushed to each page per second")->check(CLI::Range(30.0, 500.0));
  app.add_option("--web-token", web.token, "the page's command token (default: a fresh one each run)");
  app.add_option("--web-url-file", web.url_file, "write the page's URL (with the token) here once it listens");
  app.footer("Example:\n  ve_station --hrtc 127.0.0.1:7600 --role mentor --domain 17   # as the mentor's hrtc prints it\n"
             "  ve_station --observe --domain 17 --record /tmp/session.csv\n"
             "Exit codes: 0 ok, 1 run-time failure, 2 bad usage or input.");
  if (const std::optional<int> done = telementor::core::parse_command_line(app, argc, argv, "ve_station")) return *done;
  std::string why;
  const std::optional<telementor::core::Nanos> run_for = telementor::core::parse_duration(duration, {}, &why);
  if (!run_for) {
    std::fprintf(stderr, "ve_station: --duration: %s\n", why.c_str());
    return 2;
  }
  const double duration_s = telementor::core::to_seconds(*run_for);
  const std::optional<telementor::core::Nanos> alone_limit = telementor::core::parse_duration(alone_for, {}, &why);
  if (!alone_limit) {
    std::fprintf(stderr, "ve_station: --alone-timeout: %s\n", why.c_str());
    return 2;
  }

  if (cfg.observe && !hrtc.empty()) {
    std::fprintf(stderr, "ve_station: --observe takes no --hrtc\n");
    return 2;
  }
  if (!cfg.observe) {
    const auto colon = hrtc.rfind(':');
    if (hrtc.empty() || colon == std::string::npos || colon == 0 || colon + 1 == hrtc.size()) {
      std::fprintf(stderr, "ve_station: --hrtc HOST:PORT is required (got '%s')\n", hrtc.c_str());
      return 2;
    }
    cfg.hrtc_host = hrtc.substr(0, colon);
    try {
      const long port = std::stol(hrtc.substr(colon + 1));
      if (port < 1 || port > 65535) throw telementor::InvalidArgument("port");
      cfg.hrtc_port = static_cast<std::uint16_t>(port);
    } catch (const std::exception&) {
      std::fprintf(stderr, "ve_station: --hrtc '%s': port must be 1..65535\n", hrtc.c_str());
      return 2;
    }
    if (role.empty()) {
      std::fprintf(stderr, "ve_station: --role mentor|trainee is required with --hrtc (the site of that hrtc)\n");
      return 2;
    }
    cfg.role = *telementor::core::parse_role(role);
    if (key_file.empty()) {
      std::fprintf(stderr, "ve_station: --key-file FILE is required with --hrtc: the hrtc asks proof of its key (docs/security.md)\n");
      return 2;
    }
    try {
      cfg.secret = telementor::security::load_key_file(key_file);
    } catch (const telementor::KeyFileError& e) {
      std::fprintf(stderr, "ve_station: --key-file: %s\n", e.what());
      return 2;
    }
  }

  install_signal_handlers();
  std::unique_ptr<tv::VeStation> station;
  try {
    station = std::make_unique<tv::VeStation>(cfg);
  } catch (const telementor::InvalidArgument& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ve_station: %s\n", e.what());
    return 1;
  }
  station->start();
  std::unique_ptr<tv::WebServer> web_server;
  if (!web.listen.empty()) {
    try {
      web_server = tv::start_station_web(*station, web);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s\n", e.what());
      return telementor::exit_code(e);
    }
    say("web: " + web_server->url(true) + (cfg.observe ? " (read-only)" : " (with the command token)"));
  }
  std::thread commands;
  if (!cfg.observe) commands = std::thread([&] { stdin_commands(*station); });

  const bool tty = ::isatty(STDOUT_FILENO) == 1;
  const bool ansi = view_mode == "ansi" || (view_mode == "auto" && tty);
  {
    std::lock_guard lock(g_out_mutex);
    g_ansi = ansi && view_mode != "none";
  }
  const bool show = view_mode != "none";
  // Plain lines are for logs: one a second is plenty.
  const auto view_period =
      std::chrono::duration<double>(ansi ? 1.0 / refresh_hz : std::max(1.0, 1.0 / refresh_hz));
  const auto start = std::chrono::steady_clock::now();
  auto next_view = start;
  auto next_beat = start + std::chrono::seconds(1);
  auto last_company = start;  // an observer last saw another participant (pose or session entry)
  bool alone_too_long = false;
  while (!g_stop) {
    const auto now = std::chrono::steady_clock::now();
    if (duration_s > 0 && now - start >= std::chrono::duration<double>(duration_s)) break;
    if (cfg.observe && alone_limit->count() > 0) {
      const auto snap = station->snapshot();
      if (!snap.participants.empty()) last_company = now;
      if (now - last_company >= *alone_limit) {
        std::fprintf(stderr, "ve_station: no participant on DDS domain %d for %s: is a session running on this domain?\n",
                     cfg.bus.domain_id, alone_for.c_str());
        alone_too_long = true;
        break;
      }
    }
    if (show && now >= next_view) {
      const int columns = terminal_columns();
      const auto text = tv::render(station->snapshot(), station->title(), ansi, columns);
      std::lock_guard lock(g_out_mutex);
      std::fputs(text.c_str(), stdout);
      if (ansi && !cfg.observe)
        std::fprintf(stdout, "> %s\x1b[K\n", g_status.substr(0, static_cast<std::size_t>(std::max(columns - 2, 1))).c_str());
      std::fflush(stdout);
      next_view = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(view_period);
    }
    if (now >= next_beat) {
      station->heartbeat();
      next_beat = now + std::chrono::seconds(1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  g_stop = true;
  if (commands.joinable()) commands.join();
  if (web_server) web_server->stop();
  station->stop();
  if (stats) print_stats(*station);
  if (!stats_json.empty() && !write_stats_json(*station, stats_json)) {
    std::fprintf(stderr, "ve_station: cannot write %s\n", stats_json.c_str());
    return 1;
  }
  station.reset();
  return alone_too_long ? 1 : 0;
}
