// ve_web_load: N WebSocket clients on one VE station's page socket, for a fixed time, in two
// phases of equal length: first one monitoring client alone, then N clients. Prints each
// client's frame rate, the DDS-to-socket latency (a pose's publish at its source station,
// CLOCK_MONOTONIC of this host, to the frame carrying it being read by a client) p50/p99/max,
// the station's CPU in each phase (--pid), and the servo timing both hrtcs reported in the
// frames of each phase (tick compute mean/max, overruns added). Same host only (one clock).
// --stalled N adds a third phase: N clients that open the socket (a 4 KB receive buffer) and
// never read, beside the monitor: the station's RSS before, at its peak during and after
// (--pid), the frames it dropped for them and the pages it closed (its own counters, from
// the frames' "web" object), and the monitor's frame rate meanwhile (not held up).
// --servo-log FILE (repeatable; an hrtc's position log, `telementor pair --out-dir D` writes
// D/mentor.csv and D/trainee.csv, one row per servo tick with log.every_n_ticks 1): the
// servo's period percentiles in each phase, from the rows' own tick times (t, CLOCK_MONOTONIC
// of the same host), and phase 2 minus phase 1: the clients' effect on the servo, in one run.
//   ve_web_load --port P --clients 20 --phase 10s [--pid STATION_PID] [--stalled 20] [--servo-log F]...
#include <utility>  // before Asio: GCC 12 + Boost 1.74 need std::exchange declared first

#include <telementor/core/clock.hpp>
#include <telementor/core/command_line.hpp>
#include <telementor/core/duration.hpp>
#include <telementor/core/histogram.hpp>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
namespace tc = telementor::core;

namespace {

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

// utime + stime of a process, s.
double cpu_s(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), {});
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return 0.0;
  std::istringstream rest(stat.substr(close + 2));
  std::string f;
  double ticks = 0;
  for (int i = 3; i <= 15 && rest >> f; ++i)
    if (i == 14 || i == 15) ticks += std::stod(f);
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

struct Servo {
  double tick_mean_sum_us = 0, tick_max_us = 0;
  std::uint64_t n = 0, overruns_first = 0, overruns_last = 0;
};

struct Shared {
  std::mutex m;
  tc::DurationHistogram latency;
  std::map<std::string, Servo> servo;  // by role, for the current phase
  bool record_servo = false;
  nlohmann::json web;                  // the station's page-server counters, newest frame
};

// Resident set size of a process, kB (VmRSS); -1 when unknown.
long rss_kb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

class Client : public std::enable_shared_from_this<Client> {
 public:
  Client(asio::io_context& ioc, Shared& shared, bool monitor) : ws_(ioc), shared_(shared), monitor_(monitor) {}
  /// stalled: a small receive buffer and no read, ever (a page that hangs).
  void start(std::uint16_t port, bool stalled = false) {
    auto& sock = ws_.next_layer();
    sock.open(tcp::v4());
    if (stalled) sock.set_option(asio::socket_base::receive_buffer_size(4096));
    sock.connect({asio::ip::make_address("127.0.0.1"), port});
    ws_.handshake("127.0.0.1:" + std::to_string(port), "/ws");
    if (!stalled) read();
  }
  void stop() {
    beast::error_code ec;
    ws_.next_layer().close(ec);
  }
  std::atomic<std::uint64_t> frames{0};
  std::int64_t first_ns = 0, last_ns = 0;

 private:
  void read() {
    ws_.async_read(buf_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return;
      self->on_message(mono_ns());
      self->read();
    });
  }
  void on_message(std::int64_t now) {
    const auto j = nlohmann::json::parse(beast::buffers_to_string(buf_.data()), nullptr, false);
    buf_.consume(buf_.size());
    if (!j.is_object() || j.value("type", "") != "frame") return;
    if (frames++ == 0) first_ns = now;
    last_ns = now;
    std::lock_guard lock(shared_.m);
    if (monitor_ && j.contains("web")) shared_.web = j["web"];
    for (const auto& p : j["participants"]) {
      const auto id = p["id"].get<std::uint64_t>();
      const auto src = p["source_ns"].get<std::int64_t>();
      if (!p["local"].get<bool>() && src != seen_[id]) {
        seen_[id] = src;
        shared_.latency.add(tc::Nanos(now - src));
      }
      if (monitor_ && shared_.record_servo && p["has_tool"].get<bool>()) {
        Servo& s = shared_.servo[p["role"].get<std::string>()];
        const auto& sv = p["servo"];
        s.tick_mean_sum_us += sv["tick_mean_us"].get<double>();
        s.tick_max_us = std::max(s.tick_max_us, sv["tick_max_us"].get<double>());
        if (s.n++ == 0) s.overruns_first = sv["overruns"].get<std::uint64_t>();
        s.overruns_last = sv["overruns"].get<std::uint64_t>();
      }
    }
  }
  websocket::stream<tcp::socket> ws_;
  beast::flat_buffer buf_;
  Shared& shared_;
  bool monitor_;
  std::map<std::uint64_t, std::int64_t> seen_;
};

using PhaseWindows = std::vector<std::pair<std::string, std::pair<std::int64_t, std::int64_t>>>;

// The servo periods of a position log's tick times (first column, s) in each phase's window
// [t0, t1), the file read once.
std::vector<tc::DurationSummary> log_periods(const std::string& path, const PhaseWindows& phases) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("--servo-log " + path + ": cannot open");
  std::vector<tc::DurationHistogram> h(phases.size());
  std::string line;
  std::getline(in, line);  // the header
  std::int64_t last = -1;
  while (std::getline(in, line)) {
    if (in.eof()) break;  // a row the hrtc is still writing
    char* end = nullptr;
    const double t_s = std::strtod(line.c_str(), &end);
    if (end == line.c_str() || *end != ',') continue;
    const auto t = static_cast<std::int64_t>(t_s * 1e9);
    for (std::size_t i = 0; i < phases.size(); ++i) {
      const auto [t0, t1] = phases[i].second;
      if (t >= t0 && t < t1 && last >= t0) h[i].add(tc::Nanos{t - last});
    }
    last = t;
  }
  std::vector<tc::DurationSummary> out;
  for (const tc::DurationHistogram& x : h) out.push_back(x.summary());
  return out;
}

void print_periods(const std::vector<std::string>& logs, const PhaseWindows& phases) {
  for (const std::string& path : logs) {
    const std::vector<tc::DurationSummary> by_phase = log_periods(path, phases);
    for (std::size_t i = 0; i < phases.size(); ++i) {
      const tc::DurationSummary& s = by_phase[i];
      std::printf("servo period, %s, %s: n=%llu p50 %.1f us, p99 %.1f, p99.9 %.1f, max %.1f\n", path.c_str(),
                  phases[i].first.c_str(), static_cast<unsigned long long>(s.count), tc::to_us(s.p50), tc::to_us(s.p99),
                  tc::to_us(s.p999), tc::to_us(s.max));
    }
    if (by_phase.size() >= 2 && by_phase[0].count > 0 && by_phase[1].count > 0)
      std::printf("servo period, %s, phase 2 minus phase 1: p50 %+.1f us, p99 %+.1f, p99.9 %+.1f\n", path.c_str(),
                  tc::to_us(by_phase[1].p50 - by_phase[0].p50), tc::to_us(by_phase[1].p99 - by_phase[0].p99),
                  tc::to_us(by_phase[1].p999 - by_phase[0].p999));
  }
}

void print_servo(const char* phase, Shared& sh) {
  std::lock_guard lock(sh.m);
  for (const auto& [role, s] : sh.servo)
    std::printf("  %s: %-8s servo tick mean %.1f us, max %.1f us, overruns +%llu (from %llu status frames)\n", phase,
                role.c_str(), s.n ? s.tick_mean_sum_us / static_cast<double>(s.n) : 0.0, s.tick_max_us,
                static_cast<unsigned long long>(s.overruns_last - s.overruns_first),
                static_cast<unsigned long long>(s.n));
  sh.servo.clear();
}

std::uint64_t web_count(Shared& sh, const char* key) {
  std::lock_guard lock(sh.m);
  return sh.web.contains(key) ? sh.web[key].get<std::uint64_t>() : 0;
}

// Phase 3: `n` pages that never read, beside the monitor, for `len`.
void run_stalled(asio::io_context& ioc, Shared& sh, Client& monitor, std::uint16_t port, int n, tc::Nanos len, int pid) {
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the phase-2 clients' closes are in
  const long rss_before = pid ? rss_kb(pid) : -1;
  const std::uint64_t dropped0 = web_count(sh, "frames_dropped"), closed0 = web_count(sh, "clients_closed_slow");
  const std::uint64_t mon0 = monitor.frames;
  const std::int64_t t0 = mono_ns();
  std::vector<std::shared_ptr<Client>> list;
  for (int i = 0; i < n; ++i) {
    list.push_back(std::make_shared<Client>(ioc, sh, false));
    list.back()->start(port, /*stalled=*/true);
  }
  std::uint64_t peak_clients = 0;
  long rss_peak = rss_before;
  while (mono_ns() - t0 < len.count()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (pid) rss_peak = std::max(rss_peak, rss_kb(pid));
    peak_clients = std::max(peak_clients, web_count(sh, "clients"));
  }
  const double mon_hz = static_cast<double>(monitor.frames - mon0) / (static_cast<double>(mono_ns() - t0) * 1e-9);
  const std::uint64_t dropped = web_count(sh, "frames_dropped") - dropped0;
  const std::uint64_t closed = web_count(sh, "clients_closed_slow") - closed0;
  const std::uint64_t open_now = web_count(sh, "clients");
  const bool reported = [&] { std::lock_guard lock(sh.m); return sh.web.is_object(); }();
  for (const auto& c : list) c->stop();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const long rss_after = pid ? rss_kb(pid) : -1;
  if (reported)
    std::printf("phase 3 (%d stalled clients + monitor): station dropped %llu frames for them and closed %llu of %d as "
                "slow; pages open at most %llu, at the end %llu (the monitor among them); monitor %.1f frames/s\n",
                n, static_cast<unsigned long long>(dropped), static_cast<unsigned long long>(closed), n,
                static_cast<unsigned long long>(peak_clients), static_cast<unsigned long long>(open_now), mon_hz);
  else
    std::printf("phase 3 (%d stalled clients + monitor): the station's frames carry no \"web\" counters (an older "
                "ve_station): drops and closes unknown; monitor %.1f frames/s\n", n, mon_hz);
  if (pid)
    std::printf("  station RSS: before %ld kB, peak during %ld kB, after %ld kB\n", rss_before, rss_peak, rss_after);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"N WebSocket clients on a VE station's page: frame rates, DDS-to-socket latency, CPU"};
  std::uint16_t port = 0;
  int clients = 20, pid = 0, stalled = 0;
  std::string phase = "10s";
  app.add_option("--port", port, "the station's --web port (127.0.0.1)")->required();
  app.add_option("--clients", clients, "clients in the second phase")->check(CLI::Range(1, 1000));
  app.add_option("--phase", phase, "length of each phase, e.g. 10s");
  app.add_option("--pid", pid, "the station's pid, for its CPU and memory");
  app.add_option("--stalled", stalled, "a third phase: this many clients that never read")->check(CLI::Range(0, 1000));
  std::vector<std::string> servo_logs;
  app.add_option("--servo-log", servo_logs, "an hrtc position log (pair --out-dir D: D/mentor.csv): servo periods per phase")
      ->check(CLI::ExistingFile);
  PhaseWindows phases;
  if (const std::optional<int> done = telementor::core::parse_command_line(app, argc, argv, "ve_web_load")) return *done;
  std::string why;
  const auto len = tc::parse_duration(phase, {}, &why);
  if (!len) {
    std::fprintf(stderr, "ve_web_load: --phase: %s\n", why.c_str());
    return 2;
  }
  Shared sh;
  asio::io_context ioc;
  auto guard = asio::make_work_guard(ioc);
  std::thread io([&] { ioc.run(); });
  try {
    auto monitor = std::make_shared<Client>(ioc, sh, true);
    monitor->start(port);
    auto run_phase = [&](const char* name) {
      { std::lock_guard lock(sh.m); sh.record_servo = true; }
      const double c0 = pid ? cpu_s(pid) : 0.0;
      const std::int64_t t0 = mono_ns();
      std::this_thread::sleep_for(*len);
      phases.push_back({name, {t0, mono_ns()}});
      const double c1 = pid ? cpu_s(pid) : 0.0;
      if (pid) std::printf("%s: station CPU %.1f %% of one core\n", name, 100.0 * (c1 - c0) / tc::to_seconds(*len));
      print_servo(name, sh);
    };
    run_phase("phase 1 (monitor only)");
    { std::lock_guard lock(sh.m); sh.latency = tc::DurationHistogram{}; }
    std::vector<std::shared_ptr<Client>> list;
    for (int i = 0; i < clients; ++i) {
      list.push_back(std::make_shared<Client>(ioc, sh, false));
      list.back()->start(port);
    }
    run_phase(("phase 2 (" + std::to_string(clients) + " clients + monitor)").c_str());
    double min_hz = 1e9, max_hz = 0, sum_hz = 0;
    for (const auto& c : list) {
      const double hz = c->frames > 1 ? static_cast<double>(c->frames - 1) / (static_cast<double>(c->last_ns - c->first_ns) * 1e-9) : 0.0;
      min_hz = std::min(min_hz, hz);
      max_hz = std::max(max_hz, hz);
      sum_hz += hz;
      c->stop();
    }
    std::printf("frame rate per client: min %.1f Hz, mean %.1f Hz, max %.1f Hz\n", min_hz, sum_hz / clients, max_hz);
    const auto s = [&] { std::lock_guard lock(sh.m); return sh.latency.summary(); }();
    std::printf("DDS-to-socket latency over all %d clients: n=%llu p50 %.2f ms, p99 %.2f ms, max %.2f ms\n", clients,
                static_cast<unsigned long long>(s.count), tc::to_ms(s.p50), tc::to_ms(s.p99), tc::to_ms(s.max));
    if (stalled > 0) run_stalled(ioc, sh, *monitor, port, stalled, *len, pid);
    monitor->stop();
    if (!servo_logs.empty()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the logs' writers drain every 20 ms
      print_periods(servo_logs, phases);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ve_web_load: %s\n", e.what());
    guard.reset();
    ioc.stop();
    io.join();
    return 1;
  }
  guard.reset();
  ioc.stop();
  io.join();
  return 0;
}
