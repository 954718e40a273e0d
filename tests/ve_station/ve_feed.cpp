// ve_feed: a stand-in HRTC for VE station tests and demos. Runs a VeLinkServer and a
// 1 kHz loop that synthesises a tool trajectory (a seeded Lissajous figure; the
// trainee follows the mentor's figure 50 ms late), fake link counters with seeded
// loss, and real loop timing; it answers the VE station's commands like an HRTC.
//
//   ve_feed --role mentor|trainee [--port P | --port-file FILE] [--rate-hz 100]
//           [--duration S] [--seed N]
// Prints "ve_feed: listening on 127.0.0.1:PORT" and, at exit, its server counters.
#include "telementor/security/key_file.hpp"
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_server.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <thread>

namespace tv = telementor::ve_link;
using namespace std::chrono;

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr, "ve_feed: %s\nusage: ve_feed --role mentor|trainee [--port P | --port-file FILE] "
                       "--key-file FILE [--rate-hz HZ] [--duration S] [--seed N]\n", why);
  std::exit(2);
}

tv::Vec3d figure(double t) {
  constexpr double kPi = 3.14159265358979323846;
  return {40.0 * std::sin(2 * kPi * 0.5 * t), 30.0 * std::sin(2 * kPi * 0.7 * t + 0.4), 10.0 * std::sin(2 * kPi * 0.3 * t)};
}
tv::Vec3d figure_velocity(double t) {
  constexpr double kPi = 3.14159265358979323846;
  return {40.0 * 2 * kPi * 0.5 * std::cos(2 * kPi * 0.5 * t), 30.0 * 2 * kPi * 0.7 * std::cos(2 * kPi * 0.7 * t + 0.4),
          10.0 * 2 * kPi * 0.3 * std::cos(2 * kPi * 0.3 * t)};
}
}  // namespace

int main(int argc, char** argv) {
  tv::VeLinkServerConfig cfg;
  std::string port_file;
  double duration_s = 0;
  unsigned seed = 0;  // 0 = by role, so the two sites lose different packets
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage((a + " needs a value").c_str());
      return argv[++i];
    };
    try {
      if (a == "--role") {
        const auto r = telementor::core::parse_role(value());
        if (!r || *r == telementor::core::Role::observer) usage("--role must be mentor or trainee");
        cfg.role = *r;
      } else if (a == "--port") {
        cfg.port = static_cast<std::uint16_t>(std::stoi(value()));
      } else if (a == "--key-file") {
        cfg.secret = telementor::security::load_key_file(value());
      } else if (a == "--port-file") {
        port_file = value();
      } else if (a == "--rate-hz") {
        cfg.status_rate_hz = std::stod(value());
      } else if (a == "--duration") {
        duration_s = std::stod(value());
      } else if (a == "--seed") {
        seed = static_cast<unsigned>(std::stoul(value()));
      } else {
        usage(("unknown option " + a).c_str());
      }
    } catch (const std::logic_error&) {
      usage(("bad value for " + a).c_str());
    }
  }
  if (cfg.role == telementor::core::Role::unspecified) usage("--role is required");
  if (!cfg.secret) usage("--key-file is required (the key its VE station proves it holds)");
  if (seed == 0) seed = cfg.role == telementor::core::Role::mentor ? 1 : 2;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  std::unique_ptr<tv::VeLinkServer> server;
  try {
    server = std::make_unique<tv::VeLinkServer>(cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ve_feed: %s\n", e.what());
    return 1;
  }
  server->start();
  std::printf("ve_feed: listening on 127.0.0.1:%u\n", server->port());
  std::fflush(stdout);
  if (!port_file.empty()) {
    std::ofstream(port_file + ".tmp") << server->port() << "\n";
    std::rename((port_file + ".tmp").c_str(), port_file.c_str());  // readers never see a half-written file
  }

  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  tv::StatusSnapshot s;
  s.role = cfg.role;
  s.link_status = telementor::core::LinkState::handshaking;
  s.predictor = telementor::predictor::Method::adaptive;
  s.kp_n_mm = 0.2;
  s.kd_n_s_mm = 0.002;
  s.link.td_max_ms = 80.0;
  const double delay_s = 0.050;
  const auto period = microseconds(1000);
  const auto t0 = steady_clock::now();
  auto next = t0;
  double tick_sum_us = 0, tick_max_us = 0;
  std::uint64_t window_ticks = 0;
  while (!g_stop) {
    next += period;
    std::this_thread::sleep_until(next);
    const auto tick_start = steady_clock::now();
    if (tick_start - next > period) ++s.servo.overruns;
    const double t = duration<double>(tick_start - t0).count();
    if (duration_s > 0 && t >= duration_s) break;

    tv::Command c;
    while (server->poll_command(c)) {
      tv::CommandResult r = tv::CommandResult::ok;
      switch (c.kind) {
        case tv::CommandKind::start_mentoring:
          if (s.link_status != telementor::core::LinkState::up) r = tv::CommandResult::rejected;
          else s.mentoring = true;
          break;
        case tv::CommandKind::stop_mentoring: s.mentoring = false; break;
        case tv::CommandKind::set_predictor: s.predictor = c.predictor; break;
        case tv::CommandKind::set_gains:
          s.kp_n_mm = c.kp_n_mm;
          s.kd_n_s_mm = c.kd_n_s_mm;
          break;
      }
      server->reply(c.id, r);
    }

    const bool mentor = cfg.role == telementor::core::Role::mentor;
    const double local_t = mentor ? t : t - delay_s;
    s.local.position_mm = figure(local_t);
    s.local.velocity_mm_s = figure_velocity(local_t);
    if (!mentor) s.local.position_mm[0] += 2.0 * std::sin(7.0 * t);  // the trainee wobbles
    const double remote_t = mentor ? t - delay_s : t;                // what the peer does now
    s.predicted_remote.position_mm = figure(remote_t);
    s.predicted_remote.velocity_mm_s = figure_velocity(remote_t);
    for (int k = 0; k < 3; ++k) {
      const double e = s.predicted_remote.position_mm[k] - s.local.position_mm[k];
      s.guiding_force_n[k] = s.mentoring ? std::clamp(s.kp_n_mm * e, -3.0, 3.0) : 0.0;
    }
    ++s.link.packets_sent;
    if (t > 0.3) s.link_status = telementor::core::LinkState::up;  // after a pretend handshake
    if (unit(rng) < 0.01) ++s.link.packets_lost;
    else ++s.link.packets_received;
    s.link.delay_ms = delay_s * 1e3 + 2.0 * unit(rng);
    s.link.jitter_ms = 0.9 * s.link.jitter_ms + 0.1 * std::abs(s.link.delay_ms - delay_s * 1e3);
    s.hrtc_time_ns = duration_cast<nanoseconds>(tick_start.time_since_epoch()).count();
    ++s.seq;
    ++s.servo.ticks;
    server->publish_status(s);
    const double tick_us = duration<double, std::micro>(steady_clock::now() - tick_start).count();
    tick_sum_us += tick_us;
    tick_max_us = std::max(tick_max_us, tick_us);
    if (++window_ticks == 100) {
      s.servo.tick_mean_us = tick_sum_us / 100.0;
      s.servo.tick_max_us = tick_max_us;
      tick_sum_us = tick_max_us = 0;
      window_ticks = 0;
    }
  }
  server->stop();
  const auto st = server->stats();
  std::printf("ve_feed: done: connections_accepted=%llu replaced=%llu status_sent=%llu status_dropped=%llu "
              "commands=%llu rejected=%llu overruns=%llu\n",
              static_cast<unsigned long long>(st.connections_accepted),
              static_cast<unsigned long long>(st.connections_replaced), static_cast<unsigned long long>(st.status_sent),
              static_cast<unsigned long long>(st.status_dropped), static_cast<unsigned long long>(st.commands_received),
              static_cast<unsigned long long>(st.commands_rejected), static_cast<unsigned long long>(s.servo.overruns));
  return 0;
}
