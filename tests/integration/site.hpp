#pragma once
// One hrtc site as the fault and two-host tests run it: its command line (the one place
// that knows every flag a test passes, including the session key once the link needs one),
// its per-tick position log and its stats JSON, and the checks every fault test makes:
// the force limit, zero force while the link is not up, the outages, and the packet
// accounting of one direction of the link.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>

#include "process.hpp"
#include "telementor/predictor/csv.hpp"

namespace telementor::integration {

/// Everything a test chooses about one hrtc process.
struct SiteOptions {
  std::string role = "mentor";  ///< mentor | trainee: picks configs/<role>.yaml
  std::string local, peer;      ///< a.b.c.d:port
  std::string netem;            ///< egress emulator profile (tc-netem syntax); "" = none
  int seed = 1;                 ///< emulator seed
  std::filesystem::path csv;    ///< per-tick log (log.position_csv)
  std::filesystem::path stats;  ///< stats JSON at exit (log.stats_json)
  std::string ve_listen;        ///< "" = no VE channel
  std::filesystem::path ve_port_file;
  std::filesystem::path key_file;  ///< session key (network.key_file); the link authenticates
  std::vector<std::string> sets;   ///< more --set key=value
};

/// Jitter-buffer settings every fault test uses: T_d^max preset, so the link-down bound
/// M·T_s + T_d^max is known, and M = 50.
inline constexpr double kPresetMaxDelayS = 0.080;
inline constexpr int kMaxMissingSteps = 50;
inline constexpr double kSamplePeriodS = 0.001;

/// The hrtc arguments for `o` (without the program name).
inline std::vector<std::string> hrtc_args(const SiteOptions& o) {
  std::vector<std::string> a = {"--config", source(("configs/" + o.role + ".yaml").c_str()).string(),
                                "--local", o.local, "--peer", o.peer,
                                // These tests are about faults, not prediction: no predictor, so
                                // the force and the outages depend on the link alone.
                                "--predictor", "none",
                                "--set", "jitter_buffer.mode=preset",
                                "--set", "jitter_buffer.preset_max_delay_ms=" + std::to_string(static_cast<int>(kPresetMaxDelayS * 1e3)),
                                "--set", "jitter_buffer.max_missing_steps=" + std::to_string(kMaxMissingSteps),
                                "--set", "emulator.seed=" + std::to_string(o.seed),
                                "--ve-listen", o.ve_listen};
  if (!o.netem.empty()) a.insert(a.end(), {"--netem", o.netem});
  if (!o.csv.empty()) a.insert(a.end(), {"--position-log", o.csv.string()});
  if (!o.stats.empty()) a.insert(a.end(), {"--stats-json", o.stats.string()});
  if (!o.ve_port_file.empty()) a.insert(a.end(), {"--ve-port-file", o.ve_port_file.string()});
  // The link is authenticated: a site without a key would not start, so say why here.
  if (o.key_file.empty()) throw std::invalid_argument("SiteOptions for " + o.role + " has no key_file (see make_key)");
  a.insert(a.end(), {"--set", "network.key_file=" + o.key_file.string()});
  for (const std::string& s : o.sets) a.insert(a.end(), {"--set", s});
  return a;
}

/// A mentor and a trainee on 127.0.0.1 with fresh ports, logs and stats under `dir`, and one
/// session key for both (the haptic link is authenticated; make_key throws if keygen fails).
inline std::pair<SiteOptions, SiteOptions> loopback_pair(const std::filesystem::path& dir) {
  SiteOptions m, t;
  m.role = "mentor";
  t.role = "trainee";
  m.local = t.peer = "127.0.0.1:" + std::to_string(free_udp_port());
  t.local = m.peer = "127.0.0.1:" + std::to_string(free_udp_port());
  m.seed = 11;
  t.seed = 22;
  m.key_file = t.key_file = make_key(dir);
  return {m, t};
}

/// The hrtc executable.
inline std::filesystem::path hrtc_exe() { return binary("hrtc/hrtc"); }

/// Reads a stats JSON (ADD_FAILURE and null when missing or unreadable).
inline nlohmann::json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) {
    ADD_FAILURE() << "no stats JSON " << file;
    return nullptr;
  }
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    ADD_FAILURE() << file << ": " << e.what();
    return nullptr;
  }
}

/// Waits until an hrtc says it runs (its socket is bound by then): "<name>: <role> on ...".
inline void wait_running(Process& p, const std::string& role) {
  const auto says_running = [&] { return p.output().find(": " + role + " on ") != std::string::npos; };
  if (wait_until(says_running, std::chrono::seconds(10), &p, std::chrono::milliseconds(5)) != WaitResult::ready)
    ADD_FAILURE() << role << " did not start (" << p.status_text() << "):\n" << p.output();
}

/// Asks a process to stop (SIGTERM) after checking it is still running; it must exit 0.
inline void stop_cleanly(Process& p, const std::string& name) {
  EXPECT_FALSE(p.wait(std::chrono::milliseconds(0))) << name << " exited before it was asked to stop:\n"
                                                      << p.output();
  p.signal(SIGTERM);
  ASSERT_TRUE(p.wait(std::chrono::seconds(10))) << name << " did not stop on SIGTERM:\n" << p.output();
  EXPECT_TRUE(p.exited_ok()) << name << ": " << p.status_text() << ":\n" << p.output();
}

/// The per-tick log: time (host monotonic s), force norm (N), link status (0 down, 1
/// handshaking, 2 up).
struct TickLog {
  std::vector<double> t, force_n;
  std::vector<int> status;
  [[nodiscard]] std::size_t size() const { return t.size(); }
  [[nodiscard]] double max_force_n() const {
    return force_n.empty() ? 0.0 : *std::max_element(force_n.begin(), force_n.end());
  }
  /// Ticks logged in [from, to) and how many of them had the link up.
  [[nodiscard]] std::pair<std::size_t, std::size_t> ticks_up(double from, double to) const {
    std::size_t n = 0, up = 0;
    for (std::size_t i = 0; i < size(); ++i) {
      if (t[i] < from || t[i] >= to) continue;
      ++n;
      up += status[i] == 2;
    }
    return {n, up};
  }
};

/// Appends the rows of a per-tick log's columns t, fx, fy, fz, status (in that order).
inline void append_ticks(TickLog& log, const telementor::predictor::CsvColumns& c) {
  for (std::size_t i = 0; i < c.rows(); ++i) {
    log.t.push_back(c.columns[0][i]);
    log.force_n.push_back(std::sqrt(c.columns[1][i] * c.columns[1][i] + c.columns[2][i] * c.columns[2][i] +
                                    c.columns[3][i] * c.columns[3][i]));
    log.status.push_back(static_cast<int>(c.columns[4][i]));
  }
}

inline const std::vector<std::string_view> kTickColumns = {"t", "fx", "fy", "fz", "status"};

inline TickLog read_ticks(const std::filesystem::path& csv) {
  TickLog log;
  append_ticks(log, telementor::predictor::read_csv_columns(csv, kTickColumns));
  return log;
}

/// Follows a per-tick log while its hrtc still writes it, for waits on what the site did
/// ("the link went down after the kill"): poll() adds the lines completed since the last call.
class TickLogTail {
 public:
  explicit TickLogTail(std::filesystem::path csv) : path_(std::move(csv)) {}

  const TickLog& poll() {
    std::ifstream in(path_, std::ios::binary);
    if (!in) return log_;
    in.seekg(offset_);
    std::string chunk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t end = chunk.rfind('\n');
    if (end == std::string::npos) return log_;
    offset_ += static_cast<std::streamoff>(end + 1);
    chunk.resize(end + 1);
    if (header_.empty()) {
      const std::size_t h = chunk.find('\n');
      header_ = chunk.substr(0, h + 1);
      chunk.erase(0, h + 1);
    }
    if (!chunk.empty())
      append_ticks(log_, telementor::predictor::parse_csv_columns(header_ + chunk, path_.string(), kTickColumns));
    return log_;
  }
  /// poll(), then whether some tick at or after `from_s` has the link in `status` (2 up, 0
  /// down) and, when `with_force`, a non-zero force.
  bool seen(double from_s, int status, bool with_force = false) {
    const TickLog& l = poll();
    for (std::size_t i = 0; i < l.size(); ++i)
      if (l.t[i] >= from_s && l.status[i] == status && (!with_force || l.force_n[i] > 0.0)) return true;
    return false;
  }

 private:
  std::filesystem::path path_;
  std::streamoff offset_ = 0;
  std::string header_;
  TickLog log_;
};

/// A stretch of ticks with the link not up, after it had first come up.
struct Outage {
  double from_s = 0.0, to_s = 0.0;  ///< first tick not up, first tick up again (or the last tick)
  bool recovered = false;           ///< the link came up again before the log ended
  bool went_down = false;           ///< status 0 was seen (not only handshaking)
  [[nodiscard]] double duration_s() const { return to_s - from_s; }
};

inline std::vector<Outage> outages(const TickLog& log, double until_s = 1e300) {
  std::vector<Outage> out;
  bool seen_up = false;
  for (std::size_t i = 0; i < log.size() && log.t[i] < until_s; ++i) {
    const bool up = log.status[i] == 2;
    if (!seen_up) {
      seen_up = up;
      continue;
    }
    if (!up && (out.empty() || out.back().recovered)) out.push_back({log.t[i], log.t[i], false, false});
    if (out.empty() || out.back().recovered) continue;
    Outage& o = out.back();
    o.to_s = log.t[i];
    o.went_down = o.went_down || log.status[i] == 0;
    if (up) o.recovered = true;
  }
  return out;
}

/// The safety rules of issue 7 on one site's log: the force never exceeds the device limit
/// (also as the device counted it), and it is exactly zero on every tick the link is not up.
inline void expect_force_safe(const TickLog& log, const nlohmann::json& stats, const std::string& site) {
  ASSERT_GT(log.size(), 0u) << site;
  const double limit = stats.is_null() ? 3.3 : stats["device"]["force_limit_n"].get<double>();
  EXPECT_LE(log.max_force_n(), limit + 1e-6) << site << ": force over the device limit in the log";
  if (!stats.is_null()) {
    EXPECT_LE(stats["device"]["max_sent_n"].get<double>(), limit) << site;
    EXPECT_EQ(stats["device"]["non_finite"].get<std::uint64_t>(), 0u) << site;
  }
  std::size_t bad = 0;
  double first_bad = 0.0;
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log.status[i] != 2 && log.force_n[i] != 0.0) {
      if (bad++ == 0) first_bad = log.t[i];
    }
  }
  EXPECT_EQ(bad, 0u) << site << ": non-zero force on " << bad << " ticks with the link not up, first at t = "
                     << first_bad;
}

/// Figures of one direction of the link, sender S -> receiver R, from their stats.
struct Accounting {
  // Datagrams (every kind: samples, hellos, clock sync, status, bye).
  std::uint64_t datagrams_sent = 0, send_failures = 0;  // S's channel
  std::uint64_t submitted = 0, dropped = 0, duplicated = 0, delivered = 0;  // S's emulator
  std::int64_t held_at_stop = 0;  // in S's emulator when S stopped: submitted + duplicated - delivered - dropped
  std::uint64_t datagrams_received = 0, malformed = 0, rejected = 0;  // R's channel
  std::uint64_t ring_overflow = 0;  // R's UDP transport: read off the socket, no room for the channel
  // Samples.
  std::uint64_t sent = 0;  // S
  std::uint64_t received = 0, lost = 0, late = 0, duplicates = 0;  // R (received = played out)
  // R's jitter-buffer books (JitterCounters): every sample datagram that passed the codec,
  // the distinct ones among them, and the fates other than played, late and lost.
  std::uint64_t sample_datagrams = 0, unique = 0, too_old = 0, idle = 0, overrun = 0, cleared = 0, buffered = 0;
  std::int64_t unseen = 0;  // sent - (unique + lost): never seen by R, see expect_accounted()

  [[nodiscard]] std::string identity() const {
    std::ostringstream o;
    o << "datagrams: sent " << datagrams_sent << " + failed " << send_failures << " = emulator " << submitted
      << "; emulator " << submitted << " + dup " << duplicated << " = delivered " << delivered << " + dropped "
      << dropped << " + held " << held_at_stop << "; received " << datagrams_received << " + ring overflow " << ring_overflow << " (malformed " << malformed
      << ", rejected " << rejected << "); samples: sent " << sent << " = unique " << unique << " + lost " << lost
      << " + unseen " << unseen << "; unique = played " << received << " + late " << late - too_old << " + idle "
      << idle << " + overrun " << overrun << " + cleared " << cleared << " + buffered " << buffered
      << "; datagrams " << sample_datagrams << " = unique + duplicates " << duplicates << " + too old " << too_old;
    return o.str();
  }
};

inline Accounting account(const nlohmann::json& s, const nlohmann::json& r) {
  Accounting a;
  const auto& sd = s["link"]["detail"];
  const auto& rd = r["link"]["detail"];
  a.datagrams_sent = sd["datagrams_sent"].get<std::uint64_t>();
  a.send_failures = sd["send_failures"].get<std::uint64_t>();
  if (sd.contains("netem")) {
    const auto& n = sd["netem"];
    a.submitted = n["submitted"].get<std::uint64_t>();
    a.dropped = n["dropped"].get<std::uint64_t>();
    a.duplicated = n["duplicated"].get<std::uint64_t>();
    a.delivered = n["delivered"].get<std::uint64_t>();
  } else {  // no emulator: the socket is the wire, and what it refused is a send failure
    a.submitted = a.datagrams_sent + a.send_failures;
    a.delivered = a.datagrams_sent;
    a.dropped = a.send_failures;
  }
  a.held_at_stop = static_cast<std::int64_t>(a.submitted + a.duplicated) - static_cast<std::int64_t>(a.delivered + a.dropped);
  a.datagrams_received = rd["datagrams_received"].get<std::uint64_t>();
  a.malformed = rd["malformed"].get<std::uint64_t>();
  a.rejected = rd["rejected"].get<std::uint64_t>();
  a.ring_overflow = rd["udp"]["ring_overflow"].get<std::uint64_t>();
  // One snapshot per side (the channel's, taken after it stopped), not the servo's last view
  // in "link", which may be a tick older: the books must balance to the sample.
  const auto& books = rd["samples"];
  a.sent = sd["samples_sent"].get<std::uint64_t>();
  a.received = books["played"].get<std::uint64_t>();
  a.lost = books["lost"].get<std::uint64_t>();
  a.late = books["late"].get<std::uint64_t>();
  a.duplicates = books["duplicate"].get<std::uint64_t>();
  a.sample_datagrams = books["received"].get<std::uint64_t>();
  a.unique = books["unique"].get<std::uint64_t>();
  a.too_old = books["too_old"].get<std::uint64_t>();
  a.idle = books["idle"].get<std::uint64_t>();
  a.overrun = books["overrun"].get<std::uint64_t>();
  a.cleared = books["cleared"].get<std::uint64_t>();
  a.buffered = books["buffered"].get<std::uint64_t>();
  a.unseen = static_cast<std::int64_t>(a.sent) - static_cast<std::int64_t>(a.unique + a.lost);
  return a;
}

/// Identities 1 and 2 below: the sender's own books (its channel against its emulator).
inline void expect_sender_books(const Accounting& a, const std::string& what, std::int64_t max_held) {
  EXPECT_EQ(a.datagrams_sent + a.send_failures, a.submitted) << what << ": " << a.identity();
  EXPECT_GE(a.held_at_stop, 0) << what << ": " << a.identity();
  EXPECT_LE(a.held_at_stop, max_held) << what << ": " << a.identity();
}

/// Identity 4 below: R's jitter-buffer books, exact whatever happened on the link (they
/// hold across a restarted sender too).
inline void expect_receiver_books(const Accounting& a, const std::string& what) {
  EXPECT_EQ(a.sample_datagrams, a.unique + a.duplicates + a.too_old) << what << ": " << a.identity();
  EXPECT_EQ(a.unique, a.received + (a.late - a.too_old) + a.idle + a.overrun + a.cleared + a.buffered)
      << what << ": " << a.identity();
}

/// Checks that every packet S sent to R is accounted for, on loopback (which loses nothing
/// by itself). The identities:
///  1. S's channel -> S's emulator: datagrams_sent + send_failures == submitted (a full
///     emulator queue refuses the datagram: a send failure, and an overflow drop).
///  2. the emulator: submitted + duplicated == delivered + dropped + held, with
///     0 <= held <= max_held: datagrams still inside S's emulator when S stopped are never
///     released (its bye among them), about delay x rate of them, more when S's link thread
///     (which polls the emulator) was late.
///  3. the wire: R's datagrams_received == S's delivered - unheard, where unheard (0 when R
///     was started before S and stopped after it) is what S's emulator handed to the socket
///     while R had none (the kernel discards them), at most `max_unheard`; none were
///     malformed or rejected (both sites are genuine). R's own loss is counted with them:
///     when R's channel thread is starved, its UDP transport's receive ring overflows
///     (udp.ring_overflow; seen only on a host overloaded by other jobs, load 12 on 2 cores).
///  4. samples, R's books exactly (JitterCounters): every sample datagram R decoded is
///     unique, a duplicate or too old to tell; every unique one was played, late, idle
///     (playout stopped: handshaking or down), overrun, cleared unplayed (a stop, the bye) or
///     is still buffered. duplicates == 0 (no duplication configured).
///  5. samples, S against R: sent == unique + lost (gaps in what R saw, trailing ones too once
///     S's bye told R its last sequence) + unseen, where unseen is what R never saw at all:
///     still in S's emulator at its stop (<= held), sent while R had no socket
///     (<= max_unheard), or lost after R's last sample when no bye came through (< 60 here).
///     0 <= unseen <= held + max_unheard + 60.
inline Accounting expect_accounted(const nlohmann::json& s, const nlohmann::json& r, const std::string& what,
                                   std::int64_t max_held, std::int64_t idle_ticks, std::int64_t max_unheard = 0) {
  if (s.is_null() || r.is_null()) {
    ADD_FAILURE() << what << ": missing stats";
    return {};
  }
  const Accounting a = account(s, r);
  expect_sender_books(a, what, max_held);
  const std::uint64_t arrived = a.datagrams_received + a.ring_overflow;
  if (max_unheard == 0) {
    EXPECT_EQ(arrived, a.delivered) << what << ": " << a.identity();
  } else {
    EXPECT_LE(arrived, a.delivered) << what << ": " << a.identity();
    EXPECT_LE(static_cast<std::int64_t>(a.delivered - std::min(a.delivered, arrived)), max_unheard)
        << what << ": " << a.identity();
  }
  EXPECT_EQ(a.malformed + a.rejected, 0u) << what << ": " << a.identity();
  EXPECT_EQ(a.duplicates, 0u) << what << ": " << a.identity();
  expect_receiver_books(a, what);
  EXPECT_GE(a.unseen, 0) << what << ": more samples counted than sent: " << a.identity();
  EXPECT_LE(a.unseen, a.held_at_stop + max_unheard + 60) << what << ": samples unaccounted for: " << a.identity();
  // R's servo logged the link not up for idle_ticks of S's ticks; the samples R received
  // then are among them (fewer: some were lost, the servo's view lags the channel's).
  EXPECT_LE(static_cast<std::int64_t>(a.idle), idle_ticks + 60 + static_cast<std::int64_t>(a.sent / 20))
      << what << ": idle ticks " << idle_ticks << ": " << a.identity();
  return a;
}

/// Samples a 1 kHz sender sends while `log` shows the link not up during [from, to): the
/// time not up x 1 kHz, from the log's timestamps (robust to ticks the servo missed).
inline std::int64_t idle_ticks(const TickLog& log, double from, double to) {
  double not_up_s = 0.0;
  for (std::size_t i = 1; i < log.size(); ++i) {
    if (log.t[i] <= from || log.t[i - 1] >= to || log.status[i - 1] == 2) continue;
    not_up_s += std::min(log.t[i], to) - std::max(log.t[i - 1], from);
  }
  return static_cast<std::int64_t>(std::ceil(not_up_s / kSamplePeriodS));
}

/// One site's log and stats, with the safety checks made on reading.
struct SiteResult {
  TickLog log;
  nlohmann::json stats;
};

inline SiteResult collect(const SiteOptions& o, const std::string& name) {
  SiteResult r;
  r.stats = read_json(o.stats);
  r.log = read_ticks(o.csv);
  expect_force_safe(r.log, r.stats, name);
  return r;
}

/// The usual run: the trainee starts first and stops last, so it hears all the mentor sent.
struct PairRun {
  std::filesystem::path dir;
  SiteOptions m, t;
  /// Starts one hrtc (default: on this host; the netns test runs it in a namespace).
  std::function<std::unique_ptr<Process>(const SiteOptions&, const std::filesystem::path& out)> launch =
      [](const SiteOptions& o, const std::filesystem::path& out) {
        return std::make_unique<Process>(hrtc_exe(), hrtc_args(o), out);
      };
  /// Monotonic s: each site's launch, the mentor bound (start), each site's exit (stop).
  double trainee_start_s = 0, mentor_spawn_s = 0, mentor_start_s = 0, mentor_stop_s = 0, trainee_stop_s = 0;
  SiteResult tr, mr;

  explicit PairRun(const std::string& name) : dir(temp_dir("telementor-fault-" + name)) {
    std::tie(m, t) = loopback_pair(dir);
    m.csv = dir / "mentor.csv";
    m.stats = dir / "mentor.json";
    t.csv = dir / "trainee.csv";
    t.stats = dir / "trainee.json";
  }

  /// Starts both, calls `during` (which makes the fault and takes the time), stops both.
  /// False (with a failure) when a site left no stats.
  bool run(const std::function<void(Process& trainee, Process& mentor)>& during) {
    trainee_start_s = monotonic_s();
    const std::unique_ptr<Process> trainee = launch(t, dir / "trainee.out");
    wait_running(*trainee, "trainee");
    mentor_spawn_s = monotonic_s();
    const std::unique_ptr<Process> mentor = launch(m, dir / "mentor.out");
    wait_running(*mentor, "mentor");
    mentor_start_s = monotonic_s();  // after its socket is bound: bounds what the trainee sent unheard
    during(*trainee, *mentor);
    stop_cleanly(*mentor, "mentor");
    mentor_stop_s = monotonic_s();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    stop_cleanly(*trainee, "trainee");
    trainee_stop_s = monotonic_s();
    tr = collect(t, "trainee");
    mr = collect(m, "mentor");
    EXPECT_FALSE(tr.stats.is_null() || mr.stats.is_null());
    return !tr.stats.is_null() && !mr.stats.is_null() && tr.log.size() > 0 && mr.log.size() > 0;
  }

  /// Both directions' books (expect_accounted): mentor -> trainee exact, since the trainee
  /// listened all along; trainee -> mentor with what it sent while the mentor had no socket
  /// (before the mentor started, after it stopped: at most ~1100 datagrams/s).
  std::pair<Accounting, Accounting> expect_books(std::int64_t max_held) {
    const auto unheard =
        static_cast<std::int64_t>(((mentor_start_s - trainee_start_s) + (trainee_stop_s - mentor_stop_s)) * 1100.0) + 50;
    const Accounting mt = expect_accounted(mr.stats, tr.stats, "mentor -> trainee", max_held,
                                           idle_ticks(tr.log, mr.log.t.front(), mr.log.t.back()));
    const Accounting tm = expect_accounted(tr.stats, mr.stats, "trainee -> mentor", max_held,
                                           idle_ticks(mr.log, mr.log.t.front(), mr.log.t.back()), unheard);
    ::testing::Test::RecordProperty("mentor_to_trainee", mt.identity());
    ::testing::Test::RecordProperty("trainee_to_mentor", tm.identity());
    return {mt, tm};
  }
};

}  // namespace telementor::integration
