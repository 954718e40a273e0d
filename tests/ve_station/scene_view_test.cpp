#include <telementor/ve_link/ve_link_types.hpp>
#include <telementor/ve_station/pose_recorder.hpp>
#include <telementor/ve_station/scene_view.hpp>

#include <gtest/gtest.h>

#include <cctype>
#include <cstdio>
#include <vector>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace tv = telementor::ve_station;
namespace tl = telementor::ve_link;
namespace tp = telementor::proto;

namespace {
tp::VePose pose(std::uint64_t id, tp::VeRole role, std::uint64_t seq, double x, std::int64_t t_ns) {
  tp::VePose p;
  p.set_station_id(id);
  p.set_role(role);
  p.set_station_name(role == tp::VE_ROLE_MENTOR ? "m" : "t");
  p.set_seq(seq);
  p.set_source_time_ns(t_ns);
  p.mutable_tool()->mutable_position_mm()->set_x(x);
  return p;
}
}  // namespace

TEST(SceneView, LatencyReportPerStationAndPooledPerRole) {
  tv::SceneView view;
  const std::int64_t ms = 1'000'000;
  // Two trainee stations (one restarted under a new id) at 1 and 3 ms, a mentor at 2 ms.
  for (std::uint64_t k = 1; k <= 100; ++k) {
    const std::int64_t t = static_cast<std::int64_t>(k) * 10 * ms;
    view.on_pose(pose(1, tp::VE_ROLE_TRAINEE, k, 0.0, t), t + ms);
    view.on_pose(pose(2, tp::VE_ROLE_TRAINEE, k, 0.0, t), t + 3 * ms);
    view.on_pose(pose(3, tp::VE_ROLE_MENTOR, k, 0.0, t), t + 2 * ms);
  }
  const auto per_station = view.latency_report();
  ASSERT_EQ(per_station.size(), 3u);
  EXPECT_EQ(per_station.at(1).first, tp::VE_ROLE_TRAINEE);
  EXPECT_EQ(per_station.at(1).second.count, 100u);
  EXPECT_EQ(per_station.at(2).second.p50, std::chrono::milliseconds(3));  // one value: exact
  const auto by_role = view.latency_by_role();
  const auto& trainee = by_role.at(tp::VE_ROLE_TRAINEE);
  EXPECT_EQ(trainee.count, 200u);
  EXPECT_EQ(trainee.min, std::chrono::milliseconds(1));
  EXPECT_EQ(trainee.max, std::chrono::milliseconds(3));
  EXPECT_EQ(trainee.mean, std::chrono::milliseconds(2));
  EXPECT_NEAR(telementor::core::to_ms(trainee.p50), 1.0, 1.0 / 128);  // nearest rank: the 100th of 200
  const auto& all = by_role.at(tp::VE_ROLE_UNSPECIFIED);
  EXPECT_EQ(all.count, 300u);
  EXPECT_NEAR(telementor::core::to_ms(all.p50), 2.0, 2.0 / 128);
  EXPECT_EQ(by_role.at(tp::VE_ROLE_MENTOR).count, 100u);
}

TEST(SceneView, TracksRatesGapsLatencyAndTrackingError) {
  tv::SceneView view;
  const std::int64_t ms = 1'000'000;
  // 1 s of mentor poses at 100 Hz with seq 50 missing, 1 ms DDS latency; trainee 3 mm off in x.
  for (std::uint64_t k = 1; k <= 100; ++k) {
    const std::int64_t t = static_cast<std::int64_t>(k) * 10 * ms;
    if (k != 50) view.on_pose(pose(1, tp::VE_ROLE_MENTOR, k, 10.0, t), t + ms);
    view.on_pose(pose(2, tp::VE_ROLE_TRAINEE, k, 13.0, t), t + 2 * ms);
  }
  const auto s = view.snapshot(1000 * ms + 5 * ms);
  ASSERT_EQ(s.participants.size(), 2u);
  EXPECT_EQ(s.participants[0].pose.role(), tp::VE_ROLE_MENTOR);  // mentor listed first
  EXPECT_EQ(s.participants[0].seq_gaps, 1u);
  EXPECT_EQ(s.participants[0].received, 99u);
  EXPECT_NEAR(s.participants[0].rate_hz, 99.0, 1.0);
  EXPECT_EQ(s.participants[0].latency_recent.p99, std::chrono::milliseconds(1));
  EXPECT_EQ(s.participants[1].latency_recent.p50, std::chrono::milliseconds(2));
  ASSERT_TRUE(s.tracking_error_mm);
  EXPECT_NEAR(*s.tracking_error_mm, 3.0, 1e-9);
  const auto rates = view.mean_rates_hz();
  EXPECT_NEAR(rates.at(2), 100.0, 0.5);
  // Silent for 3 s: gone from the view.
  EXPECT_TRUE(view.snapshot(5000 * ms).participants.empty());
}

TEST(SceneView, LocalPoseIsNotALatencySample) {
  tv::SceneView view;
  view.on_pose(pose(1, tp::VE_ROLE_MENTOR, 1, 0.0, 100), 100, /*local=*/true);
  EXPECT_TRUE(view.latency_report().empty());
}

TEST(SceneView, SessionPicksNewestEntryPerRoleAndSkipsLeavers) {
  tv::SceneView view;
  tp::VeSessionState a;
  a.set_station_id(1);
  a.set_role(tp::VE_ROLE_TRAINEE);
  a.set_station_name("old");
  a.set_revision(5);
  a.set_source_time_ns(100);
  view.on_session(a);
  a.set_leaving(true);
  a.set_revision(6);
  a.set_source_time_ns(200);
  view.on_session(a);
  tp::VeSessionState b;  // the restarted trainee, revision counting from 1 again
  b.set_station_id(2);
  b.set_role(tp::VE_ROLE_TRAINEE);
  b.set_station_name("new");
  b.set_revision(1);
  b.set_source_time_ns(300);
  view.on_session(b);
  const auto s = view.snapshot(400);
  ASSERT_TRUE(s.session.trainee);
  EXPECT_EQ(s.session.trainee->station_name(), "new");
  EXPECT_FALSE(s.session.mentor);
}

TEST(SceneView, RenderPlainAndAnsi) {
  tv::SceneView view;
  view.on_pose(pose(1, tp::VE_ROLE_MENTOR, 1, 12.5, 0), 1'000'000);
  const auto snap = view.snapshot(2'000'000);
  const auto plain = tv::render(snap, "title", false);
  EXPECT_NE(plain.find("mentor m pos=(12.50"), std::string::npos) << plain;
  EXPECT_EQ(plain.find('\x1b'), std::string::npos);
  const auto ansi = tv::render(snap, "title", true);
  EXPECT_EQ(ansi.rfind("\x1b[H\x1b[2J", 0), 0u);
}

namespace {
// The printed width of each line, escape sequences not counted.
std::vector<std::size_t> visible_line_widths(const std::string& text) {
  std::vector<std::size_t> widths;
  std::size_t n = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\x1b') {
      while (i < text.size() && !std::isalpha(static_cast<unsigned char>(text[i]))) ++i;
      continue;
    }
    if (text[i] == '\n') {
      widths.push_back(n);
      n = 0;
      continue;
    }
    ++n;
  }
  if (n > 0) widths.push_back(n);
  return widths;
}

// A full session: both sites with different predictors, an HRTC report, long names.
tv::SceneSnapshot busy_session() {
  tv::SceneView view;
  auto m = pose(1, tp::VE_ROLE_MENTOR, 1, -12345.67, 1'000'000);
  m.set_station_name("mentor-station-with-a-long-name");
  m.set_predictor(tp::VE_PREDICTOR_ADAPTIVE);
  auto t = pose(2, tp::VE_ROLE_TRAINEE, 1, 99.5, 1'000'000);
  t.set_predictor(tp::VE_PREDICTOR_KF4);
  view.on_pose(m, 1'500'000);
  view.on_pose(t, 1'600'000, true);
  tp::VeSessionState ms;
  ms.set_station_id(1);
  ms.set_role(tp::VE_ROLE_MENTOR);
  ms.set_station_name("lab-a");
  ms.set_mentoring(true);
  ms.set_predictor(tp::VE_PREDICTOR_ADAPTIVE);
  ms.set_revision(1);
  view.on_session(ms);
  tp::VeSessionState ts = ms;
  ts.set_station_id(2);
  ts.set_role(tp::VE_ROLE_TRAINEE);
  ts.set_station_name("lab-b");
  ts.set_predictor(tp::VE_PREDICTOR_KF4);
  view.on_session(ts);
  tp::VeStatus h;
  h.mutable_predicted_remote()->mutable_position_mm()->set_x(-12345.678);
  h.mutable_guiding_force_n()->set_y(-3.25);
  h.set_kp_n_mm(0.125);
  h.set_kd_n_s_mm(0.0025);
  h.mutable_link()->set_td_max_ms(151.5);
  view.on_hrtc_status(h, 1'700'000);
  return view.snapshot(2'000'000);
}
}  // namespace

TEST(SceneView, SessionLineNamesEachSitesOwnPredictor) {
  const auto snap = busy_session();
  for (bool ansi : {false, true}) {
    const auto text = tv::render(snap, "title", ansi);
    EXPECT_NE(text.find("mentor lab-a (predictor adaptive)"), std::string::npos) << text;
    EXPECT_NE(text.find("trainee lab-b (predictor kf4)"), std::string::npos) << text;
    EXPECT_NE(text.find("mentoring on"), std::string::npos) << text;
  }
}

TEST(SceneView, TheTerminalViewFitsTheWidthItIsGiven) {
  const auto snap = busy_session();
  for (int columns : {40, 80, 120, 154, 155, 200}) {
    const auto text = tv::render(snap, "telementor VE station: mentor lab-a on DDS domain 0, a long title", true, columns);
    const auto widths = visible_line_widths(text);
    ASSERT_GT(widths.size(), 5u);
    for (std::size_t i = 0; i < widths.size(); ++i)
      EXPECT_LE(widths[i], static_cast<std::size_t>(columns)) << "line " << i << " at " << columns << " columns:\n" << text;
    // Nothing is lost by narrowing: the HRTC's figures and each participant's link
    // figures are still there, on more lines.
    std::vector<std::string> needles = {"T_d^max 151.5 ms", "kp 0.125 N/mm", "status drops 0"};
    if (columns < 155) needles.insert(needles.end(), {"overruns 0", "lost 0", "dds p50/p99"});  // else table columns
    for (const auto& needle : needles)
      EXPECT_NE(text.find(needle), std::string::npos) << needle << " at " << columns << " columns:\n" << text;
  }
  const auto wide = tv::render(snap, "title", true, 200);
  EXPECT_NE(wide.find("dds_p99"), std::string::npos) << "one table row per participant when it fits";
  const auto narrow = tv::render(snap, "title", true, 80);
  EXPECT_EQ(narrow.find("dds_p99"), std::string::npos);
  EXPECT_NE(narrow.find("dds p50/p99"), std::string::npos) << narrow;
}

TEST(PoseRecorder, WritesHeaderAndOneRowPerPoseWithUnits) {
  const std::string path = std::string(TELEMENTOR_BINARY_DIR) + "/pose_recorder_test_" + std::to_string(::getpid()) + ".csv";
  {
    tv::PoseRecorder rec(path);
    auto p = pose(7, tp::VE_ROLE_TRAINEE, 3, 1.25, 2'000'000'000);
    p.set_station_name("evil,name\n");
    rec.record(p, 2'001'500'000);
    EXPECT_EQ(rec.rows(), 1u);
  }
  std::ifstream in(path);
  std::string header, row, extra;
  ASSERT_TRUE(std::getline(in, header));
  ASSERT_TRUE(std::getline(in, row));
  EXPECT_FALSE(std::getline(in, extra));
  EXPECT_EQ(header.rfind("receive_time_s,station_id,role,station_name,seq,x_mm,y_mm,z_mm", 0), 0u);
  EXPECT_EQ(row, "2.001500,7,trainee,evil_name_,3,1.2500,0.0000,0.0000,0.000,0.000,0.000,2.000000,1.5000");
  std::remove(path.c_str());
  EXPECT_THROW(tv::PoseRecorder("/nonexistent/dir/x.csv"), std::runtime_error);
}
