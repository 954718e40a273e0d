// Faults a telementoring session must survive (issue 7), with a mentor and a trainee hrtc
// on 127.0.0.1: the peer SIGKILLed and restarted, a 5 s blackout (the emulator's
// `blackout` window), Gilbert–Elliott loss bursts averaging 30 %, the VE station SIGKILLed
// and restarted. In each: both hrtcs stay up until asked to stop and exit 0 on SIGTERM; the
// force never exceeds the device limit and is zero on every tick the link is not up
// (per-tick log); the stats say what happened (outages, time down, state changes); and
// every packet is accounted for (site.hpp, expect_accounted: the identities and why they
// hold).
//
// Timing-sensitive (link-down bounds in ms, 1 kHz servos): RUN_SERIAL, label
// "integration-serial". About 35 s in all.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include <functional>

#include "site.hpp"

using namespace telementor::integration;
namespace fs = std::filesystem;

namespace {

using std::chrono::milliseconds;

void sleep_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

/// Seconds the log shows status 0 (down), tick by tick.
double logged_down_s(const TickLog& log) {
  double s = 0.0;
  for (std::size_t i = 1; i < log.size(); ++i)
    if (log.status[i - 1] == 0) s += log.t[i] - log.t[i - 1];
  return s;
}

std::string describe(const std::vector<Outage>& v) {
  std::ostringstream o;
  for (const Outage& x : v)
    o << "[" << x.from_s << " +" << x.duration_s() << " s" << (x.went_down ? " down" : " handshaking")
      << (x.recovered ? "" : ", not recovered") << "] ";
  return o.str();
}

/// The stats' time down agrees with the log: within 0.1 s (the servo sees the link state
/// within its 10 ms publication period), plus what the log cannot see. The stats count from
/// the link thread's start to the stats' writing at exit; the log runs from the servo's first
/// tick to its last. Down at either end, the stats hold more: up to the time from the launch
/// (`spawned_s`, monotonic) to the first tick and from the last tick to the exit (`exited_s`).
/// On a loaded machine the start alone took 0.2 s (CI: 1.964 s against 1.748 s logged).
void expect_time_down_matches(const SiteResult& r, const std::string& site, double spawned_s, double exited_s) {
  const double stats_s = r.stats["link"]["detail"]["time_down_s"].get<double>();
  const double logged_s = logged_down_s(r.log);
  ASSERT_GT(r.log.size(), 1u) << site;
  const double unseen_s = (r.log.status.front() == 0 ? std::max(0.0, r.log.t.front() - spawned_s) : 0.0) +
                          (r.log.status.back() == 0 ? std::max(0.0, exited_s - r.log.t.back()) : 0.0);
  EXPECT_GE(stats_s, logged_s - 0.1) << site << ": the stats miss time down the log shows";
  EXPECT_LE(stats_s, logged_s + unseen_s + 0.1)
      << site << ": the stats count more time down than the log shows, " << unseen_s << " s of it unseen";
  ::testing::Test::RecordProperty(site + "_unlogged_s", std::to_string(unseen_s));
}

/// The passivity books (TDPA on, the shipped default) under the fault: every figure finite
/// and >= 0, the observer never below its bound, and `receiver` never counted more of
/// `sender`'s input energy than `sender` booked (energy lost in transit or during an outage is
/// missing from the count, never invented; `sender` ran longer than it was heard, so its own
/// book is at least what arrived). `sender` = nullptr when its books died with it (SIGKILL).
void expect_energy_books(const SiteResult& receiver, const SiteResult* sender, const std::string& site) {
  const auto& p = receiver.stats["passivity"];
  ASSERT_TRUE(p.is_object()) << site << ": no passivity books in the stats";
  EXPECT_EQ(p["mode"], "tdpa") << site;
  for (const char* k : {"in_mj", "out_mj", "dissipated_mj", "remote_in_mj"}) {
    ASSERT_TRUE(p[k].is_number()) << site << ": " << k << " " << p;
    EXPECT_GE(p[k].get<double>(), 0.0) << site << ": " << k;
  }
  EXPECT_GE(p["observer_min_mj"].get<double>(), -1.0) << site << ": " << p;
  EXPECT_GT(p["remote_samples"].get<std::uint64_t>(), 0u) << site << ": the peer's books never arrived";
  if (sender != nullptr) {
    EXPECT_LE(p["remote_in_mj"].get<double>(), sender->stats["passivity"]["in_mj"].get<double>() * (1 + 1e-9) + 1e-9)
        << site << ": counted more input than the peer booked";
  }
}

// --- a: the peer SIGKILLed and restarted --------------------------------------------------

TEST(Faults, PeerKilledAndRestarted) {
  const fs::path dir = temp_dir("telementor-fault-kill");
  auto [m, t] = loopback_pair(dir);
  const std::string netem = "delay 20ms 2ms loss random 1%";
  m.netem = t.netem = netem;
  t.csv = dir / "trainee.csv";
  t.stats = dir / "trainee.json";
  const double trainee_spawn_s = monotonic_s();
  Process trainee(hrtc_exe(), hrtc_args(t), dir / "trainee.out");
  wait_running(trainee, "trainee");
  SiteOptions m1 = m;
  m1.csv = dir / "mentor1.csv";
  auto mentor = std::make_unique<Process>(hrtc_exe(), hrtc_args(m1), dir / "mentor1.out");
  sleep_s(3.0);
  const double kill_s = monotonic_s();
  mentor->signal(SIGKILL);
  ASSERT_TRUE(mentor->wait(std::chrono::seconds(2)));
  sleep_s(1.5);
  const double restart_s = monotonic_s();
  SiteOptions m2 = m;
  m2.csv = dir / "mentor2.csv";
  m2.stats = dir / "mentor2.json";
  mentor = std::make_unique<Process>(hrtc_exe(), hrtc_args(m2), dir / "mentor2.out");
  sleep_s(4.0);
  stop_cleanly(*mentor, "restarted mentor");
  const double mentor_stop_s = monotonic_s();
  sleep_s(0.3);
  stop_cleanly(trainee, "trainee");
  const double trainee_exit_s = monotonic_s();

  const SiteResult tr = collect(t, "trainee");
  const SiteResult mr = collect(m2, "restarted mentor");
  ASSERT_FALSE(tr.stats.is_null());
  ASSERT_FALSE(mr.stats.is_null());

  // The kill: the trainee's link down (and its force zero, checked on every tick above)
  // within M·T_s + T_d^max + 1 ms; one outage, recovered after the restart.
  double down_at = -1.0, up_again_at = -1.0, follow_at = -1.0;
  for (std::size_t i = 0; i < tr.log.size(); ++i) {
    const double ti = tr.log.t[i];
    if (ti >= kill_s && down_at < 0 && tr.log.status[i] == 0) down_at = ti;
    if (ti >= restart_s && up_again_at < 0 && tr.log.status[i] == 2) up_again_at = ti;
    if (up_again_at >= 0 && follow_at < 0 && tr.log.force_n[i] > 0.0) follow_at = ti;
  }
  const double bound_s = kMaxMissingSteps * kSamplePeriodS + kPresetMaxDelayS + 0.001;
  ASSERT_GE(down_at, 0.0) << "the trainee's link never went down after the kill";
  EXPECT_LE(down_at - kill_s, bound_s);
  const auto out = outages(tr.log, mentor_stop_s);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.size(), 1u) << "the link flapped after the restart: " << describe(out);
  EXPECT_TRUE(out[0].went_down && out[0].recovered) << describe(out);
  ASSERT_GE(up_again_at, 0.0) << "the trainee's link never came up with the restarted mentor";
  // Followed again: the force comes back as soon as the new mentor's samples play out
  // (T_d^max) and the ramp starts, and stays on while the restarted mentor runs.
  ASSERT_GE(follow_at, 0.0) << "the restarted mentor was never followed";
  EXPECT_LE(follow_at - up_again_at, 0.5) << "no force for " << follow_at - up_again_at << " s after the link came up";
  std::size_t ticks = 0, forced = 0;
  for (std::size_t i = 0; i < tr.log.size(); ++i) {
    if (tr.log.t[i] < up_again_at + 0.6 || tr.log.t[i] >= mentor_stop_s - 0.1) continue;
    ++ticks;
    forced += tr.log.force_n[i] > 0.0;
  }
  EXPECT_GE(forced, ticks * 9 / 10)
      << "the restarted mentor guided the trainee on only " << forced << " of " << ticks
      << " ticks (its samples counted as duplicates of the killed mentor's: " << tr.stats["link"]["duplicates"]
      << "? the restarted mentor numbers from 1 again)";
  RecordProperty("down_after_kill_ms", std::to_string((down_at - kill_s) * 1e3));
  RecordProperty("outage_s", std::to_string(out[0].duration_s()));
  RecordProperty("followed_after_up_ms", std::to_string((follow_at - up_again_at) * 1e3));

  // The stats tell it: up, down, handshaking, up, and down once the mentor stopped.
  const auto& td = tr.stats["link"]["detail"];
  EXPECT_GE(td["state_changes"].get<int>(), 5) << td;
  expect_time_down_matches(tr, "trainee", trainee_spawn_s, trainee_exit_s);
  RecordProperty("trainee_time_down_s", std::to_string(td["time_down_s"].get<double>()));

  // Books: the killed mentor's counters died with it, so only the survivors' own books
  // balance exactly, and what the trainee heard from the restarted mentor. The trainee's
  // receive counters mix both mentors; the restarted mentor sent from seq 1 again, so any
  // duplicates here are its new samples mistaken for the old ones.
  const std::int64_t held = 120;  // 22 ms at 1 kHz, hellos, sync, the bye, and a late link thread
  const Accounting t_out = account(tr.stats, mr.stats);
  expect_sender_books(t_out, "trainee -> mentors", held);
  const Accounting m_out = account(mr.stats, tr.stats);
  expect_sender_books(m_out, "restarted mentor -> trainee", held);
  // The receivers' books balance exactly: the trainee's over both mentors' samples.
  expect_receiver_books(m_out, "mentors -> trainee");
  expect_receiver_books(t_out, "trainee -> restarted mentor");
  EXPECT_EQ(tr.stats["link"]["duplicates"].get<std::uint64_t>(), 0u) << m_out.identity();
  EXPECT_EQ(mr.stats["link"]["duplicates"].get<std::uint64_t>(), 0u) << t_out.identity();
  EXPECT_EQ(td["malformed"].get<int>() + td["rejected"].get<int>(), 0) << td;
  RecordProperty("trainee_to_mentor2", t_out.identity());
  RecordProperty("mentor2_to_trainee", m_out.identity());
  // The trainee heard two mentors (two epochs): its count is checked for sign and bound only.
  expect_energy_books(tr, nullptr, "trainee");
  expect_energy_books(mr, &tr, "restarted mentor");
}

// --- b: a 5 s blackout --------------------------------------------------------------------

TEST(Faults, FiveSecondBlackout) {
  PairRun r("blackout");
  // Both directions dark from 2.5 s after each emulator's start (each hrtc's) for 5 s.
  r.m.netem = r.t.netem = "delay 10ms blackout 2500ms 5s";
  ASSERT_TRUE(r.run([](Process&, Process&) { sleep_s(10.0); }));
  const SiteResult& tr = r.tr;
  const SiteResult& mr = r.mr;
  const double mentor_stop_s = r.mentor_stop_s;

  // One outage each, of the blackout's length (less the M·T_s + T_d^max = 130 ms it takes to
  // notice, plus the handshake after it), recovered.
  for (const auto* s : {&tr, &mr}) {
    const std::string site = s == &tr ? "trainee" : "mentor";
    const auto out = outages(s->log, mentor_stop_s - 0.05);
    ASSERT_EQ(out.size(), 1u) << site << ": " << describe(out);
    EXPECT_TRUE(out[0].went_down && out[0].recovered) << site << ": " << describe(out);
    EXPECT_GT(out[0].duration_s(), 5.0 - 0.13 - 0.05) << site << ": " << describe(out);
    EXPECT_LT(out[0].duration_s(), 6.0) << site << ": " << describe(out);
    RecordProperty(site + "_outage_s", std::to_string(out[0].duration_s()));
    const auto& d = s->stats["link"]["detail"];
    EXPECT_GE(d["state_changes"].get<int>(), 4) << site << d;
    expect_time_down_matches(*s, site, s == &tr ? r.trainee_start_s : r.mentor_spawn_s,
                             s == &tr ? r.trainee_stop_s : r.mentor_stop_s);
    RecordProperty(site + "_time_down_s", std::to_string(d["time_down_s"].get<double>()));
    // The trainee still follows once the link is back.
    const auto [n, up] = s->log.ticks_up(out[0].to_s + 0.6, mentor_stop_s - 0.1);
    EXPECT_GT(up, n * 9 / 10) << site << ": link not up after the blackout";
  }
  const auto trainee_out = outages(tr.log, mentor_stop_s - 0.05);
  ASSERT_FALSE(trainee_out.empty());
  std::size_t forced = 0;
  for (std::size_t i = 0; i < tr.log.size(); ++i)
    forced += tr.log.t[i] > trainee_out[0].to_s && tr.log.t[i] < mentor_stop_s && tr.log.force_n[i] > 0.0;
  EXPECT_GT(forced, 1000u) << "the trainee was not guided after the blackout";

  // Books; the samples of the 5 s at 1 kHz are lost (gaps once the link is back). The window
  // is on the emulator's clock at send time: a link thread that stalled just before it sends
  // its backlog into the window, so a few % more on a loaded host; a servo that misses ticks
  // (a sanitized build: 4798 under ASan) sends a few % fewer.
  expect_energy_books(tr, &mr, "trainee");
  expect_energy_books(mr, &tr, "mentor");
  const auto [mt, tm] = r.expect_books(100);
  for (const Accounting* a : {&mt, &tm}) {
    EXPECT_GE(a->lost, 4500u) << a->identity();
    EXPECT_LE(a->lost, 5250u) << a->identity();
    EXPECT_GE(a->dropped, a->lost) << a->identity();
  }
}

// --- c: Gilbert–Elliott loss bursts -------------------------------------------------------

TEST(Faults, GilbertElliottBurstsOfThirtyPercent) {
  PairRun r("ge");
  // Good -> bad 4.3 %, bad -> good 10 %, every datagram lost in the bad state: bursts of 10
  // datagrams on average, in the bad state 0.043 / 0.143 = 30 % of the time, so 30 % lost.
  // A burst longer than M = 50 (0.9^49 = 0.6 % of them) takes the link down.
  r.m.netem = r.t.netem = "delay 10ms loss gemodel 4.3% 10% 100% 0%";
  ASSERT_TRUE(r.run([](Process&, Process&) { sleep_s(6.0); }));
  const SiteResult& tr = r.tr;
  const SiteResult& mr = r.mr;
  const double mentor_start_s = r.mentor_start_s, mentor_stop_s = r.mentor_stop_s;
  expect_energy_books(tr, &mr, "trainee");
  expect_energy_books(mr, &tr, "mentor");
  const auto [mt, tm] = r.expect_books(100);
  for (const Accounting* a : {&mt, &tm}) {
    const double loss = static_cast<double>(a->lost) / static_cast<double>(a->sent);
    EXPECT_GT(loss, 0.2) << a->identity();
    EXPECT_LT(loss, 0.4) << a->identity();
    // Loopback loses nothing by itself: every lost sample was dropped by the emulator.
    EXPECT_GE(a->dropped, a->lost) << "samples went missing that the emulator did not drop: " << a->identity();
  }
  RecordProperty("loss_mentor_to_trainee", std::to_string(static_cast<double>(mt.lost) / static_cast<double>(mt.sent)));

  // The link rides the bursts: up on most ticks; any outage went down cleanly and came back.
  for (const auto* s : {&tr, &mr}) {
    const std::string site = s == &tr ? "trainee" : "mentor";
    const auto [n, up] = s->log.ticks_up(mentor_start_s + 1.0, mentor_stop_s - 0.1);
    EXPECT_GT(up, n * 7 / 10) << site << ": link up on " << up << " of " << n << " ticks";
    const auto out = outages(s->log, mentor_stop_s - 0.05);
    for (const Outage& o : out) EXPECT_TRUE(o.recovered) << site << ": " << describe(out);
    RecordProperty(site + "_outages", std::to_string(out.size()));
    RecordProperty(site + "_up_fraction", std::to_string(static_cast<double>(up) / static_cast<double>(n)));
    expect_time_down_matches(*s, site, s == &tr ? r.trainee_start_s : r.mentor_spawn_s,
                             s == &tr ? r.trainee_stop_s : r.mentor_stop_s);
  }
  // Guided through it: the trainee felt a force on most ticks with the link up.
  const auto [n, up] = tr.log.ticks_up(mentor_start_s + 1.5, mentor_stop_s - 0.1);
  std::size_t forced = 0;
  for (std::size_t i = 0; i < tr.log.size(); ++i)
    forced += tr.log.t[i] >= mentor_start_s + 1.5 && tr.log.t[i] < mentor_stop_s - 0.1 && tr.log.force_n[i] > 0.0;
  EXPECT_GT(forced, up / 2) << "of " << n << " ticks";
}

// --- d: the VE station SIGKILLed and restarted --------------------------------------------

std::uint16_t wait_port_file(const fs::path& file, Process& owner) {
  std::optional<std::uint16_t> port;
  if (wait_until([&] { return (port = telementor::core::read_port_file(file)).has_value(); }, std::chrono::seconds(10), &owner,
                 milliseconds(20)) == WaitResult::ready)
    return *port;
  ADD_FAILURE() << "no VE port in " << file << ":\n" << owner.output();
  return 0;
}

TEST(Faults, VeStationKilledAndRestarted) {
  const fs::path ve_exe = binary("ve_station/ve_station");
  if (!fs::exists(ve_exe)) GTEST_SKIP() << "this build has no ve_station";
  PairRun r("ve");
  r.m.netem = r.t.netem = "delay 10ms 1ms";
  r.t.ve_listen = "127.0.0.1:0";
  r.t.ve_port_file = r.dir / "trainee.ve_port";
  double kill_s = 0.0, station_stop_s = 0.0;
  ASSERT_TRUE(r.run([&](Process& trainee, Process&) {
    const std::uint16_t port = wait_port_file(r.t.ve_port_file, trainee);
    const int domain = telementor::core::free_dds_domain().value_or(0);
    ASSERT_NE(port, 0);
    ASSERT_NE(domain, 0) << "no free DDS domain";
    auto station_args = [&](const std::string& name) {
      return std::vector<std::string>{"--hrtc", "127.0.0.1:" + std::to_string(port), "--domain", std::to_string(domain),
                                      "--role", "trainee", "--key-file", r.t.key_file.string(), "--name", name, "--view", "none", "--dds-profile",
                                      source("configs/dds_profile.xml").string(), "--stats-json",
                                      (r.dir / (name + ".json")).string()};
    };
    // Each station draws a plain view, so the test sees when its HRTC's statuses arrive
    // (readiness: under TSan, DDS and the handshake take seconds), then runs 2 s more.
    auto start_served = [&](const std::string& name) {
      std::vector<std::string> args = station_args(name);
      for (std::size_t i = 0; i + 1 < args.size(); ++i)
        if (args[i] == "--view") args[i + 1] = "plain";
      args.insert(args.end(), {"--refresh-hz", "10"});
      const fs::path out = r.dir / (name + ".out");
      auto p = std::make_unique<Process>(ve_exe, args, out);
      const auto served = [&] {
        std::ifstream in(out);
        const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        return text.find("HRTC: predicted remote") != std::string::npos;
      };
      EXPECT_EQ(wait_until(served, std::chrono::seconds(30), p.get()), WaitResult::ready)
          << name << " never showed its HRTC's status";
      sleep_s(2.0);
      return p;
    };
    auto station = start_served("station1");
    kill_s = monotonic_s();
    station->signal(SIGKILL);
    ASSERT_TRUE(station->wait(std::chrono::seconds(2)));
    sleep_s(0.5);
    station = start_served("station2");
    stop_cleanly(*station, "restarted VE station");
    station_stop_s = monotonic_s();
  }));
  ASSERT_GT(station_stop_s, 0.0);
  const SiteResult& tr = r.tr;
  const SiteResult& mr = r.mr;

  // The trainee's hrtc took both connections and is not connected at the end.
  ASSERT_TRUE(tr.stats.contains("ve")) << tr.stats.dump();
  const auto& ve = tr.stats["ve"];
  EXPECT_EQ(ve["connections_accepted"].get<int>(), 2) << ve;
  EXPECT_EQ(ve["protocol_errors"].get<int>(), 0) << ve;
  EXPECT_FALSE(ve["client_connected"].get<bool>()) << ve;
  // The restarted station was served: 100 status frames/s for the 2 s after it first showed
  // one (less on a loaded host).
  const nlohmann::json s2 = read_json(r.dir / "station2.json");
  if (!s2.is_null()) {
    EXPECT_GT(s2["hrtc"]["status_received"].get<int>(), 50) << s2;
  }
  RecordProperty("ve", ve.dump());

  // The haptic link shares nothing with the VE channel: up through the kill and restart
  // (the slack is for a loaded 2-core host, where the link may blink by itself).
  for (const auto* s : {&tr, &mr}) {
    const std::string site = s == &tr ? "trainee" : "mentor";
    const auto [n, up] = s->log.ticks_up(kill_s - 0.5, station_stop_s);
    EXPECT_GT(n, 2500u) << site << ": the servo did not log at 1 kHz";
    EXPECT_GE(up, n * 9 / 10) << site << ": link up on " << up << " of " << n << " ticks";
    RecordProperty(site + "_outages", std::to_string(outages(s->log, r.mentor_stop_s - 0.05).size()));
  }
  (void)r.expect_books(100);
}

}  // namespace
