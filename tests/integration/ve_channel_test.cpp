// The real hrtc's VE channel: a VeLinkClient (what ve_station runs) connects to an hrtc
// process, receives its status at the configured rate, and every command gets one
// answer that the next status frames reflect (predictor, gains, mentoring); an
// out-of-limits gain is refused; the hrtc keeps servoing after the station leaves.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <telementor/ve_link/ve_link_client.hpp>
#include "telementor/security/key_file.hpp"

#include <condition_variable>
#include <mutex>
#include <optional>

#include "process.hpp"

using namespace telementor::integration;
namespace tv = telementor::ve_link;
namespace tp = telementor::proto;

namespace {

std::uint16_t wait_port(const std::filesystem::path& file, Process& p) {
  for (int i = 0; i < 500; ++i) {
    std::ifstream in(file);
    long port = 0;
    if (in >> port && port > 0) return static_cast<std::uint16_t>(port);
    if (p.wait(std::chrono::milliseconds(0))) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "no VE port in " << file << "; hrtc output:\n" << p.output();
  return 0;
}

struct Received {
  std::mutex m;
  std::condition_variable cv;
  std::vector<tp::VeStatus> statuses;
  bool up = false;
  std::string detail;
};

// Sends one command and waits for its reply.
tp::VeCommandResult command(tv::VeLinkClient& c, tp::VeCommand cmd) {
  std::mutex m;
  std::condition_variable cv;
  std::optional<tp::VeCommandResult> result;
  c.send(std::move(cmd), [&](const tp::VeCommandReply& r) {
    std::lock_guard l(m);
    result = r.result();
    cv.notify_all();
  });
  std::unique_lock l(m);
  cv.wait_for(l, std::chrono::seconds(5), [&] { return result.has_value(); });
  return result.value_or(tp::VE_RESULT_UNSPECIFIED);
}

// Waits until a status frame received after now satisfies `pred`.
bool status_soon(Received& r, const std::function<bool(const tp::VeStatus&)>& pred) {
  std::unique_lock l(r.m);
  const std::size_t from = r.statuses.size();
  return r.cv.wait_for(l, std::chrono::seconds(3), [&] {
    for (std::size_t i = from; i < r.statuses.size(); ++i)
      if (pred(r.statuses[i])) return true;
    return false;
  });
}

TEST(VeChannel, RealHrtcServesStatusAndAnswersEveryCommand) {
  const auto dir = temp_dir("telementor-vechannel");
  const auto token = make_key(dir);  // the VE token the station proves it holds
  Process hrtc(binary("hrtc/hrtc"),
               {"--config", source("configs/mentor.yaml").string(), "--solo", "--ve-listen", "127.0.0.1:0",
                "--set", "network.ve_token_file=" + token.string(),
                "--ve-port-file", (dir / "ve.port").string(), "--stats-json", (dir / "mentor.json").string()},
               dir / "hrtc.out");
  const std::uint16_t port = wait_port(dir / "ve.port", hrtc);
  ASSERT_NE(port, 0);
  // The line it prints is the station's whole command line: address, role and the key.
  const std::string pasteable = "ve_station --hrtc 127.0.0.1:" + std::to_string(port) + " --role mentor --key-file " +
                                token.lexically_normal().string() + " --domain N";
  EXPECT_NE(hrtc.output().find(pasteable), std::string::npos) << hrtc.output();

  Received rx;
  tv::VeLinkClientConfig cfg;
  cfg.port = port;
  cfg.role = telementor::core::Role::mentor;
  cfg.station_name = "test-station";
  cfg.secret = telementor::security::load_key_file(token);
  auto client = std::make_unique<tv::VeLinkClient>(
      cfg,
      [&](const tp::VeStatus& s) {
        std::lock_guard l(rx.m);
        rx.statuses.push_back(s);
        rx.cv.notify_all();
      },
      [&](bool up, const tp::VeHelloAck&, const std::string& detail) {
        std::lock_guard l(rx.m);
        rx.up = up;
        rx.detail = detail;
        rx.cv.notify_all();
      });
  client->start();
  ASSERT_TRUE(status_soon(rx, [](const tp::VeStatus&) { return true; })) << hrtc.output();

  // Defaults from configs/mentor.yaml: adaptive predictor, mentoring on, scheduled gains.
  {
    std::lock_guard l(rx.m);
    const tp::VeStatus& s = rx.statuses.back();
    EXPECT_EQ(s.role(), tp::VE_ROLE_MENTOR);
    EXPECT_EQ(s.predictor(), tp::VE_PREDICTOR_ADAPTIVE);
    EXPECT_TRUE(s.mentoring());
    EXPECT_NEAR(s.kp_n_mm(), 0.20, 1e-9);  // the schedule's 0 ms row (solo: no delay)
    EXPECT_EQ(s.link_status(), tp::VE_LINK_DOWN);  // --solo
    EXPECT_DOUBLE_EQ(s.servo().period_us(), 1000.0);
  }

  tp::VeCommand c;
  c.mutable_set_predictor()->set_predictor(tp::VE_PREDICTOR_KF4);
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OK);
  EXPECT_TRUE(status_soon(rx, [](const tp::VeStatus& s) { return s.predictor() == tp::VE_PREDICTOR_KF4; }));
  c.mutable_set_predictor()->set_predictor(tp::VE_PREDICTOR_AUTO);
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OK);
  EXPECT_TRUE(status_soon(rx, [](const tp::VeStatus& s) { return s.predictor() == tp::VE_PREDICTOR_AUTO; }));

  c.Clear();
  c.mutable_set_gains()->set_kp_n_mm(5.0);  // configs: ve_kp_max_n_mm 1.0
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OUT_OF_LIMITS);
  c.Clear();
  c.mutable_set_gains()->set_kp_n_mm(0.1);
  c.mutable_set_gains()->set_kd_n_s_mm(0.001);
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OK);
  EXPECT_TRUE(status_soon(rx, [](const tp::VeStatus& s) {
    return std::abs(s.kp_n_mm() - 0.1) < 1e-12 && std::abs(s.kd_n_s_mm() - 0.001) < 1e-12;
  }));

  c.Clear();
  c.mutable_stop_mentoring();
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OK);
  EXPECT_TRUE(status_soon(rx, [](const tp::VeStatus& s) { return !s.mentoring(); }));
  c.Clear();
  c.mutable_start_mentoring();
  EXPECT_EQ(command(*client, c), tp::VE_RESULT_OK);
  EXPECT_TRUE(status_soon(rx, [](const tp::VeStatus& s) { return s.mentoring(); }));

  // Rate on the hrtc's own clock over a second of frames: the configured 100 Hz.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  {
    std::lock_guard l(rx.m);
    ASSERT_GT(rx.statuses.size(), 50u);
    const auto& first = rx.statuses.front();
    const auto& last = rx.statuses.back();
    const double span_s = static_cast<double>(last.hrtc_time_ns() - first.hrtc_time_ns()) * 1e-9;
    const double rate_hz = static_cast<double>(rx.statuses.size() - 1) / span_s;
    RecordProperty("status_rate_hz", std::to_string(rate_hz));
    EXPECT_GT(rate_hz, 70.0);
    EXPECT_LT(rate_hz, 101.0);
    EXPECT_GT(last.servo().ticks(), first.servo().ticks());
    for (std::size_t i = 1; i < rx.statuses.size(); ++i)
      ASSERT_GT(rx.statuses[i].seq(), rx.statuses[i - 1].seq());
  }

  // The station goes away: the hrtc carries on servoing and stops cleanly.
  client.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE(hrtc.wait(std::chrono::milliseconds(0))) << hrtc.output();
  hrtc.signal(SIGTERM);
  ASSERT_TRUE(hrtc.wait(std::chrono::seconds(5)));
  EXPECT_TRUE(hrtc.exited_ok()) << hrtc.output();
  std::ifstream in(dir / "mentor.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["ve"]["connections_accepted"].get<int>(), 1);
  EXPECT_EQ(j["ve"]["commands_applied"].get<int>(), 5);  // kf4, auto, gains, stop, start
  EXPECT_EQ(j["ve"]["commands_received"].get<int>(), 6);  // and the refused gains
  EXPECT_GT(j["servo"]["ticks"].get<std::uint64_t>(), 1000u);
}

TEST(VeChannel, NoKeyForTheVeStationMeansNoVeChannel) {
  // authenticate false and no key: nothing a VE station could prove, so the hrtc refuses to
  // listen rather than let any local process steer it (issue 19).
  const auto dir = temp_dir("telementor-venokey");
  Process hrtc(binary("hrtc/hrtc"),
               {"--config", source("configs/mentor.yaml").string(), "--solo", "--ve-listen", "127.0.0.1:0", "--set",
                "network.authenticate=false"},
               dir / "hrtc.out");
  ASSERT_TRUE(hrtc.wait(std::chrono::seconds(10)));
  EXPECT_TRUE(WIFEXITED(hrtc.status()) && WEXITSTATUS(hrtc.status()) == 2) << hrtc.output();
  EXPECT_NE(hrtc.output().find("network.ve_token_file"), std::string::npos) << hrtc.output();
}

TEST(VeChannel, ListenAddressIsValidatedWithFileLineAndKey) {
  const auto dir = temp_dir("telementor-vecfg");
  std::ofstream(dir / "bad.yaml") << "role: mentor\nnetwork:\n  ve_listen: localhost:x\n";
  Process hrtc(binary("hrtc/hrtc"), {"--config", (dir / "bad.yaml").string(), "--solo"}, dir / "hrtc.out");
  ASSERT_TRUE(hrtc.wait(std::chrono::seconds(10)));
  EXPECT_TRUE(WIFEXITED(hrtc.status()) && WEXITSTATUS(hrtc.status()) == 2) << hrtc.output();
  EXPECT_NE(hrtc.output().find("bad.yaml:3:14: network.ve_listen:"), std::string::npos) << hrtc.output();
}

}  // namespace
