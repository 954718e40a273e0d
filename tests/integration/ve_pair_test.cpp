// telementor pair with its VE stations and a late-joining observer, real processes on
// 127.0.0.1 (~6 s session): the observer's record holds both participants' poses at
// >= 50 Hz each and the session state reaches it; the trainee's VE station is SIGKILLed
// mid-session: both hrtcs keep servoing with their haptic link up, pair restarts the
// station and it reconnects to its hrtc.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <map>

#include "process.hpp"
#include "telementor/predictor/csv.hpp"

using namespace telementor::integration;

namespace {

struct Rows {
  std::size_t n = 0;
  double first = 0.0, last = 0.0;
  std::string role;
};

// Per station_id: rows and receive-time span of the observer's record.
std::map<std::string, Rows> read_record(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("receive_time_s,station_id,role,", 0), 0u) << line;
  std::map<std::string, Rows> out;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string t, id, role;
    std::getline(ss, t, ',');
    std::getline(ss, id, ',');
    std::getline(ss, role, ',');
    Rows& r = out[id];
    const double ts = std::stod(t);
    if (r.n == 0) r.first = ts;
    r.last = ts;
    r.role = role;
    ++r.n;
  }
  return out;
}

// Whether a record being written holds at least 60 complete rows of each site (the checks
// below want 50 of each station incarnation); a partial last line, or no header yet, counts
// as not yet.
bool observer_sees_both_sites(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::string line;
  if (!std::getline(in, line) || line.rfind("receive_time_s,station_id,role,", 0) != 0) return false;
  int mentor = 0, trainee = 0;
  while (std::getline(in, line)) {
    if (std::count(line.begin(), line.end(), ',') < 12) continue;
    mentor += line.find(",mentor,") != std::string::npos;
    trainee += line.find(",trainee,") != std::string::npos;
  }
  return mentor >= 60 && trainee >= 60;
}

TEST(VePair, ObserverRecordsBothSitesAndAKilledStationComesBackWhileTheHrtcsServo) {
  const auto dir = temp_dir("telementor-vepair");
  Process pair(binary("tools/telementor"),
               {"pair", "--json", "--duration", "6s", "--skip", "1s", "--delay", "10ms", "--predictor", "none", "--observers", "1",
                "--observers-after", "1s", "--out-dir", dir.string(), "--configs", source("configs").string(),
                "--hrtc", binary("hrtc/hrtc").string(), "--ve-station", binary("ve_station/ve_station").string()},
               dir / "pair.out");

  // Kill the trainee's VE station once the late observer is in: its record (flushed about
  // once a second) holds poses of both sites. Waiting for that, not for a fixed time.
  const auto pid_file = dir / "trainee_ve.pid";
  ASSERT_EQ(wait_until([&] { return std::filesystem::exists(pid_file); }, std::chrono::seconds(20)),
            telementor::core::WaitResult::ready)
      << pair.output();
  ASSERT_EQ(wait_until([&] { return observer_sees_both_sites(dir / "observer0.csv"); }, std::chrono::seconds(20)),
            telementor::core::WaitResult::ready)
      << "the observer never recorded both sites; pair output:\n" << pair.output();
  pid_t victim = 0;
  std::ifstream(pid_file) >> victim;
  ASSERT_GT(victim, 0);
  const double kill_s = monotonic_s();
  ASSERT_EQ(::kill(victim, SIGKILL), 0);

  ASSERT_TRUE(pair.wait(std::chrono::seconds(40))) << pair.output();
  const std::string out = pair.output();
  ASSERT_TRUE(pair.exited_ok()) << out;
  const nlohmann::json j = nlohmann::json::parse(out.substr(out.rfind("\n{") == std::string::npos ? 0 : out.rfind("\n{")));

  // Both VE stations: the trainee's restarted once, and its hrtc took the second connection.
  ASSERT_EQ(j["stations"].size(), 2u) << j.dump(1);
  for (const auto& s : j["stations"]) {
    const bool trainee = s["role"] == "trainee";
    EXPECT_EQ(s["restarts"].get<int>(), trainee ? 1 : 0) << s;
    EXPECT_GE(s["hrtc"]["connections"].get<int>(), 1) << s;
    EXPECT_GT(s["hrtc"]["status_received"].get<int>(), 50) << s;
    // Each station hears the other one over DDS.
    EXPECT_GT(s["poses_received"][trainee ? "mentor" : "trainee"].get<int>(), 50) << s;
  }
  EXPECT_EQ(j["trainee"]["ve"]["connections_accepted"].get<int>(), 2) << j["trainee"]["ve"];
  EXPECT_EQ(j["mentor"]["ve"]["connections_accepted"].get<int>(), 1) << j["mentor"]["ve"];

  // The late observer: session state arrived, both roles received, latency measured.
  ASSERT_EQ(j["observers"].size(), 1u);
  const auto& obs = j["observers"][0];
  EXPECT_GE(obs["first_session_ms"].get<double>(), 0.0) << obs;
  EXPECT_GT(obs["poses_received"]["mentor"].get<int>(), 200) << obs;
  EXPECT_GT(obs["poses_received"]["trainee"].get<int>(), 200) << obs;
  EXPECT_GT(obs["dds_latency_ms"]["p50"].get<double>(), 0.0);
  RecordProperty("observer_dds_p50_ms", std::to_string(obs["dds_latency_ms"]["p50"].get<double>()));
  RecordProperty("observer_dds_p99_ms", std::to_string(obs["dds_latency_ms"]["p99"].get<double>()));
  const std::string obs_log = [&] {
    std::ifstream in(dir / "observer0.out");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }();
  EXPECT_NE(obs_log.find(" mentoring on"), std::string::npos) << obs_log;

  // The record: every station at >= 50 Hz; the trainee's two incarnations are two ids.
  const auto rec = read_record(dir / "observer0.csv");
  int mentors = 0, trainees = 0;
  for (const auto& [id, r] : rec) {
    const double rate = r.last > r.first ? static_cast<double>(r.n - 1) / (r.last - r.first) : 0.0;
    EXPECT_GE(r.n, 50u) << r.role << " " << id;
    EXPECT_GE(rate, 50.0) << r.role << " " << id << ": " << r.n << " rows over " << r.last - r.first << " s";
    mentors += r.role == "mentor";
    trainees += r.role == "trainee";
  }
  EXPECT_EQ(mentors, 1);
  EXPECT_EQ(trainees, 2) << "the restarted trainee station should appear as a second station";

  // Both hrtcs servoed through the kill with the haptic link up: ~1 kHz log rows, status up.
  const std::vector<std::string_view> cols = {"t", "status"};
  for (const char* site : {"mentor", "trainee"}) {
    const auto log = telementor::predictor::read_csv_columns(dir / (std::string(site) + ".csv"), cols);
    std::size_t rows = 0, up = 0;
    for (std::size_t i = 0; i < log.rows(); ++i) {
      const double t = log.columns[0][i];
      if (t < kill_s || t >= kill_s + 1.0) continue;
      ++rows;
      up += log.columns[1][i] == 2.0;
    }
    EXPECT_GT(rows, 900u) << site << " ticks logged in the second after the kill";
    // The VE channel shares nothing with the haptic link; the slack is for a loaded CI host,
    // where the link itself may blink (M = 50 silent ticks) regardless of the VE stations.
    EXPECT_GE(up, rows * 9 / 10) << site << ": haptic link mostly down in the second after the kill";
  }
}

}  // namespace
