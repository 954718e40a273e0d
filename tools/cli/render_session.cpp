// telementor render-session: the live 6-DOF session of Chapter 4. A 1 kHz loop in wall-clock
// time on the simulated Freedom6S (rendering::LiveSession: the renderer, the device and the
// study's hand tapping the ball, Case I and Case II in turn), for --duration, with the
// compensation switched at run time by a schedule (--switch 3s:direct) and by commands on
// stdin ("method direct", "stiffness 0.4", "stop"), and every tick's holding-point wrench
// logged to a CSV.
//
// Threads: the servo thread (SCHED_FIFO when granted) sleeps to absolute deadlines with
// hrtc's periodic wait (sleep_until_monotonic, next_deadline, ServoTiming) and ticks the
// session; the command thread reads stdin and hands a method or a stiffness over through
// atomics, taken between ticks; the log thread drains a lock-free queue of fixed-size rows
// into FILE.part, renamed to FILE once the session ended and every row is on disk.
// Why a subcommand and not an hrtc mode: docs/hardness.md, "Live session".
//
//   telementor render-session --duration 10s --switch 3s:direct --switch 6s:variable-stiffness --out live.csv
#include <nlohmann/json.hpp>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <boost/lockfree/spsc_queue.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "files.hpp"
#include "stick_on_ball_config.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/core/thread_priority.hpp"
#include "telementor/hrtc/host_baseline.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/rendering/live_session.hpp"
#include "telementor/sweep/plot.hpp"

namespace telementor::cli {

namespace {

namespace r = telementor::rendering;
using namespace std::chrono_literals;

struct Options {
  std::string config;
  std::vector<std::string> sets;
  std::string duration = "10s";
  double stiffness_n_mm = 0.3;
  std::string method = "none";
  std::vector<std::string> switches;
  double holding_mm = 0.0;
  std::string tap_period = "500ms";
  std::string out = "out/hardness/live.csv";
  std::string plot;
  bool json = false;
  bool no_stdin = false;
  int priority = 80;
  int cpu = -1;
};

r::Method method_flag(const std::string& name, const std::string& flag) {
  const auto m = r::parse_method(name);
  if (!m) throw UsageError(flag + ": unknown method '" + name + "' (expected " + r::method_list() + ")");
  return *m;
}

// Everything the user typed, checked against the config before anything is opened or written.
r::LiveConfig live_config(const Options& o, core::Nanos duration) {
  const StickOnBallConfig cfg = load_stick_on_ball(o.config, hrtc::parse_overrides(o.sets));
  r::LiveConfig c;
  c.study = cfg.study;
  const double k_lin_n_mm = c.study.renderer.limits.linear_n_m / 1e3;
  if (!std::isfinite(o.stiffness_n_mm) || o.stiffness_n_mm <= 0.0 || o.stiffness_n_mm > k_lin_n_mm)
    throw UsageError("--stiffness " + fixed(o.stiffness_n_mm, 3) + ": must be > 0 and at most k_max at the distal-stage centre, " +
                     fixed(k_lin_n_mm, 3) + " N/mm (device.linear_stiffness_n_mm)");
  c.stiffness_n_m = o.stiffness_n_mm * 1e3;
  c.holding_m = o.holding_mm * 1e-3;
  const double length_mm = c.study.renderer.scene.stylus_length_m * 1e3;
  if (o.holding_mm != 0.0 && !(o.holding_mm > 0.0 && o.holding_mm < length_mm))
    throw UsageError("--holding-mm " + fixed(o.holding_mm, 1) + ": the holding point is off the stylus (0 to " + fixed(length_mm, 1) +
                     " mm, scene.stylus_length_mm)");
  c.tap_period = duration_flag("--tap-period", o.tap_period, {.allow_zero = false});
  c.method = method_flag(o.method, "--method");
  for (const std::string& s : o.switches) {
    const std::size_t colon = s.find(':');
    if (colon == std::string::npos) throw UsageError("--switch " + s + ": expected TIME:METHOD, e.g. 3s:direct");
    const core::Nanos at = duration_flag("--switch", s.substr(0, colon), {.allow_zero = true});
    if (at >= duration) throw UsageError("--switch " + s + ": after the end of the session (--duration " + o.duration + ")");
    c.switches.push_back({at, method_flag(s.substr(colon + 1), "--switch " + s)});
  }
  std::stable_sort(c.switches.begin(), c.switches.end(), [](const r::MethodSwitch& a, const r::MethodSwitch& b) { return a.at < b.at; });
  try {
    c.validate();  // what the flags above do not cover (the holding point's room for both cases, ...)
  } catch (const InvalidArgument& e) {
    // "field: why" of the library, said with the flag that set the field.
    const std::string what = e.what();
    const auto is = [&](const char* field) { return what.rfind(field, 0) == 0; };
    const std::string flag = is("holding_m:")      ? "--holding-mm"
                             : is("tap_period:")   ? "--tap-period"
                             : is("stiffness_n_m:") ? "--stiffness"
                                                    : "--config/--set " + what.substr(0, what.find(':'));
    throw UsageError(flag + ": " + what.substr(what.find(": ") == std::string::npos ? 0 : what.find(": ") + 2));
  }
  return c;
}

const char* const kHeader =
    "t_s,tick,tap,method,case,contact,hp_force_x_n,hp_force_y_n,hp_force_z_n,hp_torque_x_nm,hp_torque_y_nm,hp_torque_z_nm,"
    "depth_mm,k_commanded_n_mm,k_max_n_mm,k_clamped,wrench_clamped,sent_force_n,sent_torque_nm\n";

int write_row(std::FILE* f, const r::LiveSample& s) {
  return std::fprintf(f, "%.6f,%llu,%u,%s,%u,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%d,%d,%.6g,%.6g\n", core::to_seconds(s.t),
                      static_cast<unsigned long long>(s.tick), static_cast<unsigned>(s.tap), std::string(r::to_string(s.method)).c_str(),
                      static_cast<unsigned>(s.tap_case),
                      s.contact ? 1 : 0, s.hp_force_n.x(), s.hp_force_n.y(), s.hp_force_n.z(), s.hp_torque_nm.x(), s.hp_torque_nm.y(),
                      s.hp_torque_nm.z(), s.depth_m * 1e3, s.k_commanded_n_m / 1e3, s.k_max_n_m / 1e3, s.k_clamped ? 1 : 0,
                      s.wrench_clamped ? 1 : 0, s.sent_force_n.norm(), s.sent_torque_nm.norm());
}

// Ctrl-C (SIGINT) and SIGTERM end the session as "stop" does: the log is completed.
std::atomic<bool>* g_stop = nullptr;
extern "C" void on_signal(int) {
  if (g_stop != nullptr) g_stop->store(true);
}

// What the command thread hands the servo thread: -1 / NaN when nothing is pending.
struct Requests {
  std::atomic<int> method{-1};
  std::atomic<double> stiffness_n_m{std::numeric_limits<double>::quiet_NaN()};
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> refused{0};
};
static_assert(std::atomic<double>::is_always_lock_free && std::atomic<int>::is_always_lock_free &&
              std::atomic<bool>::is_always_lock_free);

// One line of stdin: "method NAME", "stiffness N_MM", "stop"; an empty line or "#..." is
// nothing. Returns "" or what is wrong with it (a bad command is reported and ignored: it
// never stops the session).
std::string command(const std::string& line, Requests& q, double k_lin_n_m) {
  std::istringstream in(line);
  std::string verb, arg, extra;
  in >> verb >> arg >> extra;
  if (verb.empty() || verb[0] == '#') return {};
  if (!extra.empty()) return "expected one argument";
  if (verb == "method") {
    const auto m = r::parse_method(arg);
    if (!m) return "unknown method '" + arg + "' (expected " + r::method_list() + ")";
    q.method.store(static_cast<int>(*m), std::memory_order_release);
    return {};
  }
  if (verb == "stiffness") {
    char* end = nullptr;
    const double k = std::strtod(arg.c_str(), &end);
    if (arg.empty() || *end != '\0' || !(k > 0.0) || k * 1e3 > k_lin_n_m)
      return "stiffness '" + arg + "': expected N/mm, > 0 and at most " + fixed(k_lin_n_m / 1e3, 3);
    q.stiffness_n_m.store(k * 1e3, std::memory_order_release);
    return {};
  }
  if (verb == "stop" && arg.empty()) {
    q.stop.store(true, std::memory_order_release);
    return {};
  }
  return "unknown command '" + verb + "' (expected: method NAME, stiffness N_MM, stop)";
}

// Reads stdin until EOF or `done`, polling so that it never holds up the end of the session.
void read_commands(Requests& q, const std::atomic<bool>& done, double k_lin_n_m) {
  std::string pending;
  std::uint64_t line_no = 0;
  char buf[512];
  while (!done.load(std::memory_order_acquire)) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    const int ready = ::poll(&p, 1, 100);
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) return;
    if (ready == 0) continue;
    const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) return;  // EOF (or a closed stdin): no more commands, the session goes on
    pending.append(buf, static_cast<std::size_t>(n));
    for (std::size_t eol; (eol = pending.find('\n')) != std::string::npos;) {
      const std::string line = pending.substr(0, eol);
      pending.erase(0, eol + 1);
      ++line_no;
      const std::string why = command(line, q, k_lin_n_m);
      if (why.empty()) {
        if (line.find_first_not_of(" \t\r") != std::string::npos && line[line.find_first_not_of(" \t\r")] != '#') {
          q.accepted.fetch_add(1);
          std::cerr << "render-session: stdin:" << line_no << ": " << line << " (from the next tick)\n";
        }
      } else {
        q.refused.fetch_add(1);
        std::cerr << "render-session: stdin:" << line_no << ": " << why << "; ignored\n";
      }
    }
  }
}

using RowQueue = boost::lockfree::spsc_queue<r::LiveSample>;

// What the servo thread leaves behind for the report.
struct ServoOutcome {
  core::RealtimeResult realtime;
  std::uint64_t dropped = 0;  ///< rows the log queue had no room for
  std::array<std::uint64_t, 4> method_ticks{};
  core::Nanos ran{0};
};

// The 1 kHz loop: hrtc's absolute-deadline wait and timing, one LiveSession tick per period.
void servo(r::LiveSession& session, RowQueue& rows, Requests& q, hrtc::ServoTiming& timing, core::Nanos duration,
           const core::RealtimeRequest& rt, ServoOutcome& out) {
  out.realtime = core::apply_realtime_to_this_thread(rt);
  const core::Nanos period = core::from_seconds(1.0 / session.config().study.servo_rate_hz);
  const core::Nanos start = hrtc::monotonic_now();
  core::Nanos deadline = start;
  while (deadline - start < duration && !q.stop.load(std::memory_order_acquire)) {
    hrtc::sleep_until_monotonic(deadline);
    const core::Nanos wake = hrtc::monotonic_now();
    if (const int m = q.method.exchange(-1, std::memory_order_acq_rel); m >= 0) session.set_method(static_cast<r::Method>(m));
    if (const double k = q.stiffness_n_m.exchange(std::numeric_limits<double>::quiet_NaN()); !std::isnan(k)) (void)session.set_stiffness(k);
    const r::LiveSample s = session.tick(wake - start);
    if (!rows.push(s)) ++out.dropped;
    ++out.method_ticks[static_cast<std::size_t>(s.method)];
    const core::Nanos done = hrtc::monotonic_now();
    timing.record(deadline, wake, done, period);
    std::uint64_t missed = 0;
    deadline = hrtc::next_deadline(deadline, done, period, missed);
    timing.add_missed(missed);
  }
  out.ran = hrtc::monotonic_now() - start;
}

// Drains the queue into `f` until `done` and the queue is empty. Returns the rows taken;
// `failed` is set at the first failed write (the caller removes the partial file).
std::uint64_t drain(RowQueue& rows, std::FILE* f, const std::atomic<bool>& done, bool& failed) {
  std::uint64_t n = 0;
  r::LiveSample s;
  for (;;) {
    bool any = false;
    while (rows.pop(s)) {
      any = true;
      if (!failed && write_row(f, s) < 0) failed = true;
      ++n;
    }
    if (!any) {
      if (done.load(std::memory_order_acquire) && rows.read_available() == 0) return n;
      std::this_thread::sleep_for(5ms);
    }
  }
}

nlohmann::ordered_json report(const r::LiveSession& session, const hrtc::ServoTiming& timing, const ServoOutcome& out,
                              const Requests& q, std::uint64_t rows, const std::string& path) {
  const r::LiveCounters& c = session.counters();
  const r::LiveConfig& cfg = session.config();
  nlohmann::ordered_json j;
  j["duration_s"] = core::to_seconds(out.ran);
  j["rate_hz"] = cfg.study.servo_rate_hz;
  j["realtime"] = out.realtime.granted_text().empty() ? "none" : out.realtime.granted_text();
  j["realtime_refused"] = out.realtime.refused_text();
  j["ticks"] = c.ticks;
  j["overruns"] = timing.overruns();
  j["missed"] = timing.missed();
  j["period_us"] = hrtc::latency_us(timing.period().summary());
  j["compute_us"] = hrtc::latency_us(timing.compute().summary());
  j["stiffness_n_mm"] = session.stiffness() / 1e3;
  j["holding_mm"] = session.user().holding_m * 1e3;
  j["method_at_end"] = std::string(r::to_string(session.method()));
  j["method_changes"] = c.method_changes;
  j["commands"] = {{"accepted", q.accepted.load()}, {"refused", q.refused.load()}};
  for (r::Method m : r::kMethods) {
    const std::string name(r::to_string(m));
    const auto& t = c.taps_by_method[static_cast<std::size_t>(m)];
    j["taps_by_method"][name] = {{"I", t[0]}, {"II", t[1]}};
    j["ticks_by_method"][name] = out.method_ticks[static_cast<std::size_t>(m)];
  }
  j["taps"] = c.taps;
  j["taps_without_contact"] = c.taps_without_contact;
  j["contact_ticks"] = c.contact_ticks;
  j["peak_hp_force_n"] = c.peak_hp_force_n;
  j["peak_hp_torque_nm"] = c.peak_hp_torque_nm;
  j["peak_sent_force_n"] = c.peak_sent_force_n;
  j["force_limit_n"] = session.device().limits().force_n;
  j["peak_sent_torque_nm"] = c.peak_sent_torque_nm;
  j["torque_limit_nm"] = session.device().limits().torque_nm;
  j["k_clamps"] = c.k_clamps;
  j["wrench_clamps"] = c.wrench_clamps;
  j["rows"] = rows;
  j["rows_dropped"] = out.dropped;
  j["out"] = path;
  return j;
}

std::string text(const nlohmann::ordered_json& j) {
  std::ostringstream s;
  const auto us = [](const nlohmann::ordered_json& d) {
    return fixed(d["p50"].get<double>(), 1) + " / " + fixed(d["p99"].get<double>(), 1) + " / " + fixed(d["max"].get<double>(), 1);
  };
  s << "live session: " << fixed(j["duration_s"].get<double>(), 2) << " s at " << fixed(j["rate_hz"].get<double>(), 0) << " Hz ("
    << j["realtime"].get<std::string>();
  if (!j["realtime_refused"].get<std::string>().empty()) s << "; refused: " << j["realtime_refused"].get<std::string>();
  s << ")\n  ticks " << j["ticks"] << ", overruns " << j["overruns"] << ", missed deadlines " << j["missed"] << "\n"
    << "  period p50 / p99 / max " << us(j["period_us"]) << " us; tick compute " << us(j["compute_us"]) << " us\n"
    << "  stiffness " << fixed(j["stiffness_n_mm"].get<double>(), 3) << " N/mm, holding point " << fixed(j["holding_mm"].get<double>(), 1)
    << " mm; method changes " << j["method_changes"] << " (stdin commands: " << j["commands"]["accepted"] << " taken, "
    << j["commands"]["refused"] << " refused)\n"
    << "  taps " << j["taps"] << " (" << j["taps_without_contact"] << " never reached the ball); by method, Case I / Case II:\n";
  for (r::Method m : r::kMethods) {
    const std::string name(r::to_string(m));
    s << "    " << name << std::string(20 - name.size(), ' ') << j["taps_by_method"][name]["I"] << " / " << j["taps_by_method"][name]["II"]
      << "   (" << j["ticks_by_method"][name] << " ticks)\n";
  }
  s << "  peak at the holding point: " << fixed(j["peak_hp_force_n"].get<double>(), 3) << " N, "
    << fixed(j["peak_hp_torque_nm"].get<double>() * 1e3, 1) << " N·mm; sent to the device: " << fixed(j["peak_sent_force_n"].get<double>(), 3)
    << " N (limit " << fixed(j["force_limit_n"].get<double>(), 2) << "), " << fixed(j["peak_sent_torque_nm"].get<double>() * 1e3, 1)
    << " N·mm (limit " << fixed(j["torque_limit_nm"].get<double>() * 1e3, 0) << ")\n"
    << "  k_max bound hit on " << j["k_clamps"] << " ticks, wrench clamped on " << j["wrench_clamps"] << "\n"
    << "  wrote " << j["rows"] << " rows to " << j["out"].get<std::string>() << " (" << j["rows_dropped"] << " dropped)\n";
  return s.str();
}

int run(const Options& o) {
  const core::Nanos duration = duration_flag("--duration", o.duration, {.allow_zero = false});
  if (duration > 1h) throw UsageError("--duration " + o.duration + ": at most 1h");
  if (o.priority < 0 || o.priority > 99) throw UsageError("--priority: expected 0 (no SCHED_FIFO) to 99");
  if (o.cpu < -1) throw UsageError("--cpu: expected -1 (none) or a CPU number");
  if (o.out.empty()) throw UsageError("--out: a file name is required");
  const std::filesystem::path out = o.out;
  const std::filesystem::path part = out.string() + ".part";
  if (!o.config.empty()) refuse_overwriting_inputs({o.config}, {out, part}, "--out");
  r::LiveConfig lc = live_config(o, duration);
  r::LiveSession session(lc);
  const double k_lin_n_m = lc.study.renderer.limits.linear_n_m;

  // Set-up (allocations) done here, before the loop: the queue holds 64 s of rows.
  const auto ticks = static_cast<std::size_t>(core::to_seconds(duration) * lc.study.servo_rate_hz);
  RowQueue rows(std::min<std::size_t>(ticks + 16, 1u << 16));
  auto timing = std::make_unique<hrtc::ServoTiming>();
  if (out.has_parent_path()) {
    std::error_code ec;
    std::filesystem::create_directories(out.parent_path(), ec);
    if (ec) throw IoError("--out: cannot create " + out.parent_path().string(), ec);
  }
  std::FILE* f = std::fopen(part.c_str(), "w");
  if (f == nullptr) throw IoError("--out: cannot write " + part.string(), std::error_code(errno, std::generic_category()));
  bool write_failed = std::fputs(kHeader, f) < 0;

  Requests q;
  g_stop = &q.stop;
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  std::atomic<bool> done{false};
  std::uint64_t written = 0;
  ServoOutcome outcome;
  std::thread writer([&] { written = drain(rows, f, done, write_failed); });
  std::thread commands;
  if (!o.no_stdin) commands = std::thread([&] { read_commands(q, done, k_lin_n_m); });
  const core::RealtimeRequest rt{.priority = o.priority, .cpu = o.cpu, .lock_memory = false};
  std::thread loop([&] { servo(session, rows, q, *timing, duration, rt, outcome); });
  loop.join();
  ::signal(SIGINT, SIG_DFL);
  ::signal(SIGTERM, SIG_DFL);
  g_stop = nullptr;
  done.store(true, std::memory_order_release);
  writer.join();
  if (commands.joinable()) commands.join();
  write_failed = std::fclose(f) != 0 || write_failed;
  std::error_code ec;
  if (write_failed) {
    std::filesystem::remove(part, ec);
    throw IoError("--out: writing " + part.string() + " failed (removed)", std::make_error_code(std::errc::io_error));
  }
  std::filesystem::rename(part, out, ec);
  if (ec) throw IoError("--out: cannot rename " + part.string() + " to " + out.string(), ec);

  const nlohmann::ordered_json j = report(session, *timing, outcome, q, written, out.string());
  std::string plot_note;
  if (!o.plot.empty())
    plot_note = sweep::run_plot(sweep::find_plot_script("plot_live.py", "TELEMENTOR_PLOT_LIVE"), {out.string(), o.plot}, o.plot);
  if (o.json)
    std::cout << j.dump(2) << "\n";
  else
    std::cout << text(j) << (plot_note.empty() ? "" : "  " + plot_note + "\n");
  // A log with holes, or taps that never touched the ball, cannot be trusted as a record.
  if (outcome.dropped > 0)
    throw RunError("the log queue overflowed: " + std::to_string(outcome.dropped) + " rows missing from " + out.string());
  if (session.counters().taps_without_contact > 0)
    throw RunError(std::to_string(session.counters().taps_without_contact) + " scripted taps never reached the ball");
  return 0;
}

const bool registered = register_command(
    {"render-session",
     "the live 6-DOF session of Chapter 4: 1 kHz on the simulated Freedom6S with a tapping hand, compensation switchable at run time",
     [](CLI::App& sub) -> Runner {
       auto o = std::make_shared<Options>();
       sub.add_option("--config", o->config, "configs/stick_on_ball.yaml (default: the built-in thesis values)");
       sub.add_option("--set", o->sets, "override a key: --set device.force_limit_n=2 (repeatable)");
       sub.add_option("--duration", o->duration, "how long the session runs (a duration with its unit, e.g. 10s)");
       sub.add_option("--stiffness", o->stiffness_n_mm, "the ball's stiffness, N/mm (> 0, at most device.linear_stiffness_n_mm)");
       sub.add_option("--method", o->method, "the compensation at the start: " + r::method_list());
       sub.add_option("--switch", o->switches, "TIME:METHOD, e.g. 3s:direct: switch the compensation at that session time (repeatable)");
       sub.add_option("--holding-mm", o->holding_mm, "the holding point along the stylus, mm (0: the seeded user's, drawn from users.holding_mm)");
       sub.add_option("--tap-period", o->tap_period, "one tap starts every TAP_PERIOD (>= 150ms)");
       sub.add_option("--out", o->out, "the per-tick CSV log (written to FILE.part, renamed at the end)");
       sub.add_option("--plot", o->plot, "also draw the holding-point force and torque to this PNG (tools/plot_live.py)");
       sub.add_flag("--json", o->json, "print the report as JSON");
       sub.add_flag("--no-stdin", o->no_stdin, "ignore stdin (else lines 'method NAME', 'stiffness N_MM', 'stop' are commands)");
       sub.add_option("--priority", o->priority, "SCHED_FIFO priority of the loop, 1-99 (best effort; 0: none)");
       sub.add_option("--cpu", o->cpu, "pin the loop to this CPU (-1: no affinity)");
       return [o] { return run(*o); };
     }});

}  // namespace

}  // namespace telementor::cli
