// VeLinkClient (the VE station's side) against a real VeLinkServer on 127.0.0.1: the
// handshake and the HRTC's limits, status frames as the HRTC published them, commands both
// answered by the HRTC and refused by the server, a command with no HRTC, a refused
// handshake, and reconnecting after the VE station or the HRTC restarts. Waits are bounded
// polls on what the client reports, never timing assertions.
#include "telementor/error.hpp"
#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/ve_link_client.hpp>
#include <telementor/ve_link/ve_link_server.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include "telementor/core/process.hpp"

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;
namespace core = telementor::core;
using telementor::predictor::Method;
using namespace std::chrono_literals;

namespace {

telementor::security::SessionKey site_key(std::uint8_t fill = 7) {
  std::array<std::uint8_t, telementor::security::kKeyBytes> b{};
  b.fill(fill);
  return telementor::security::SessionKey(b);
}

bool soon(const std::function<bool()>& pred) { return core::wait_until(pred, 5000ms, nullptr, 2ms) == core::WaitResult::ready; }

tv::VeLinkServerConfig server_config(std::uint16_t port = 0) {
  tv::VeLinkServerConfig c;
  c.port = port;
  c.role = telementor::core::Role::mentor;
  c.status_rate_hz = 200.0;
  c.limits.kp_max_n_mm = 2.0;
  c.limits.kd_max_n_s_mm = 0.01;
  c.secret = site_key();
  return c;
}

// An HRTC reduced to its VE channel: a server, a thread publishing a status every 5 ms and
// answering commands the way the real one does (ok), remembering the last one.
class FakeHrtc {
 public:
  explicit FakeHrtc(std::uint16_t port = 0) : server_(server_config(port)) {
    server_.start();
    thread_ = std::thread([this] { loop(); });
  }
  ~FakeHrtc() {
    stop_ = true;
    thread_.join();
  }
  [[nodiscard]] std::uint16_t port() const noexcept { return server_.port(); }
  [[nodiscard]] tv::VeLinkServer& server() noexcept { return server_; }
  std::optional<tv::Command> last_command() {
    std::lock_guard lock(mutex_);
    return last_;
  }

 private:
  void loop() {
    std::uint64_t seq = 0;
    while (!stop_) {
      tv::StatusSnapshot s;
      s.seq = ++seq;
      s.hrtc_time_ns = static_cast<std::int64_t>(seq) * 5'000'000;
      s.role = telementor::core::Role::mentor;
      s.local.position_mm = {static_cast<double>(seq), 2.0, 3.0};
      s.link.packets_lost = 7;
      s.link.td_max_ms = 80.0;
      s.link_status = telementor::core::LinkState::up;
      s.servo.ticks = seq * 5;
      s.predictor = Method::kf4;
      (void)server_.publish_status(s);
      tv::Command c;
      while (server_.poll_command(c)) {
        {
          std::lock_guard lock(mutex_);
          last_ = c;
        }
        (void)server_.reply(c.id, tv::CommandResult::ok);
      }
      std::this_thread::sleep_for(5ms);
    }
  }

  tv::VeLinkServer server_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::optional<tv::Command> last_;
  std::thread thread_;
};

// What a client saw, filled on its I/O thread.
struct Seen {
  std::mutex mutex;
  std::optional<tp::VeStatus> last_status;
  std::optional<tp::VeHelloAck> ack;
  std::atomic<int> ups{0}, downs{0};
  std::atomic<std::uint64_t> statuses{0};

  tv::VeLinkClient::StatusHandler on_status() {
    return [this](const tp::VeStatus& s) {
      std::lock_guard lock(mutex);
      last_status = s;
      ++statuses;
    };
  }
  tv::VeLinkClient::ConnectionHandler on_connection() {
    return [this](bool up, const tp::VeHelloAck& a, const std::string&) {
      if (up) {
        std::lock_guard lock(mutex);
        ack = a;
        ++ups;
      } else {
        ++downs;
      }
    };
  }
};

tv::VeLinkClientConfig client_config(std::uint16_t port) {
  tv::VeLinkClientConfig c;
  c.port = port;
  c.station_name = "client-test";
  c.role = telementor::core::Role::mentor;
  c.retry_interval = 50ms;
  c.silence_timeout = 500ms;
  c.command_timeout = 1000ms;
  c.secret = site_key();
  return c;
}

// Sends one command and waits for its one reply.
tp::VeCommandReply round_trip(tv::VeLinkClient& client, const tp::VeCommand& c, std::uint32_t* id = nullptr) {
  std::mutex m;
  std::optional<tp::VeCommandReply> reply;
  const std::uint32_t sent = client.send(c, [&](const tp::VeCommandReply& r) {
    std::lock_guard lock(m);
    reply = r;
  });
  if (id != nullptr) *id = sent;
  EXPECT_TRUE(soon([&] {
    std::lock_guard lock(m);
    return reply.has_value();
  })) << "no reply";
  std::lock_guard lock(m);
  return reply.value_or(tp::VeCommandReply{});
}

}  // namespace

TEST(VeLinkClient, ConnectsWithTheHrtcsLimitsAndReceivesItsStatus) {
  FakeHrtc hrtc;
  Seen seen;
  tv::VeLinkClient client(client_config(hrtc.port()), seen.on_status(), seen.on_connection());
  client.start();
  ASSERT_TRUE(soon([&] { return seen.statuses > 3; }));
  EXPECT_TRUE(client.connected());
  EXPECT_EQ(seen.ups, 1);
  std::lock_guard lock(seen.mutex);
  ASSERT_TRUE(seen.ack.has_value());
  EXPECT_TRUE(seen.ack->accepted());
  EXPECT_EQ(seen.ack->hrtc_role(), tp::VE_ROLE_MENTOR);
  EXPECT_DOUBLE_EQ(seen.ack->kp_max_n_mm(), 2.0);
  EXPECT_DOUBLE_EQ(seen.ack->kd_max_n_s_mm(), 0.01);
  EXPECT_DOUBLE_EQ(seen.ack->status_rate_hz(), 200.0);
  // The status as the HRTC published it, through the wire enum and back.
  const tp::VeStatus& s = *seen.last_status;
  EXPECT_GT(s.seq(), 0u);
  EXPECT_DOUBLE_EQ(s.local().position_mm().x(), static_cast<double>(s.seq()));
  EXPECT_EQ(s.role(), tp::VE_ROLE_MENTOR);
  EXPECT_EQ(s.link_status(), tp::VE_LINK_UP);
  EXPECT_EQ(s.predictor(), tp::VE_PREDICTOR_KF4);
  EXPECT_EQ(s.link().packets_lost(), 7u);
  EXPECT_DOUBLE_EQ(s.link().td_max_ms(), 80.0);
  EXPECT_EQ(s.servo().ticks(), s.seq() * 5);
  const tv::VeLinkClientStats st = client.stats();
  EXPECT_EQ(st.connections, 1u);
  EXPECT_GE(st.status_received, 4u);
  EXPECT_EQ(st.protocol_errors, 0u);
}

TEST(VeLinkClient, CommandsAreAnsweredOncePerCommandByTheHrtcOrTheServer) {
  FakeHrtc hrtc;
  Seen seen;
  tv::VeLinkClient client(client_config(hrtc.port()), seen.on_status(), seen.on_connection());
  client.start();
  ASSERT_TRUE(soon([&] { return client.connected(); }));

  tp::VeCommand pick;
  pick.mutable_set_predictor()->set_predictor(tp::VE_PREDICTOR_AUTO);
  std::uint32_t id = 0;
  tp::VeCommandReply r = round_trip(client, pick, &id);
  EXPECT_EQ(r.result(), tp::VE_RESULT_OK) << r.message();
  EXPECT_EQ(r.command_id(), id);
  const std::optional<tv::Command> c = hrtc.last_command();
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->id, id);
  EXPECT_EQ(c->kind, tv::CommandKind::set_predictor);
  EXPECT_EQ(c->predictor, Method::auto_select);

  // Gains outside the HRTC's limits never reach it: the server answers.
  tp::VeCommand gains;
  gains.mutable_set_gains()->set_kp_n_mm(5.0);
  gains.mutable_set_gains()->set_kd_n_s_mm(0.001);
  r = round_trip(client, gains, &id);
  EXPECT_EQ(r.result(), tp::VE_RESULT_OUT_OF_LIMITS);
  EXPECT_EQ(r.command_id(), id);
  EXPECT_EQ(hrtc.last_command()->kind, tv::CommandKind::set_predictor);
  EXPECT_EQ(client.stats().commands_sent, 2u);
  EXPECT_EQ(client.stats().replies_received, 2u);
}

TEST(VeLinkClient, ACommandWithNoHrtcGetsALocalTimeout) {
  std::uint16_t nobody = 0;  // a port an HRTC listened on a moment ago, and nothing does now
  {
    tv::VeLinkServer gone(server_config());
    nobody = gone.port();
  }
  Seen seen;
  tv::VeLinkClient client(client_config(nobody), seen.on_status(), seen.on_connection());
  client.start();
  tp::VeCommand start;
  start.mutable_start_mentoring();
  const tp::VeCommandReply r = round_trip(client, start);
  EXPECT_EQ(r.result(), tp::VE_RESULT_TIMEOUT);
  EXPECT_FALSE(client.connected());
  EXPECT_EQ(seen.ups, 0);
  EXPECT_GE(client.stats().connect_attempts, 1u);
}

TEST(VeLinkClient, ARefusedHandshakeIsReportedAndNeverCountsAsConnected) {
  FakeHrtc hrtc;  // a mentor's
  Seen seen;
  tv::VeLinkClientConfig cfg = client_config(hrtc.port());
  cfg.role = telementor::core::Role::trainee;
  tv::VeLinkClient client(cfg, seen.on_status(), seen.on_connection());
  client.start();
  ASSERT_TRUE(soon([&] { return client.last_error().find("refused the handshake") != std::string::npos; }))
      << client.last_error();
  EXPECT_NE(client.last_error().find("trainee"), std::string::npos) << client.last_error();
  EXPECT_FALSE(client.connected());
  EXPECT_EQ(seen.ups, 0);
  EXPECT_EQ(seen.statuses, 0u);
  EXPECT_GE(hrtc.server().stats().handshakes_failed, 1u);
}

TEST(VeLinkClient, AStationWithAnotherKeyIsRefusedAndNeverConnects) {
  FakeHrtc hrtc;
  Seen seen;
  tv::VeLinkClientConfig cfg = client_config(hrtc.port());
  cfg.secret = site_key(8);
  tv::VeLinkClient client(cfg, seen.on_status(), seen.on_connection());
  client.start();
  ASSERT_TRUE(soon([&] { return client.stats().auth_failed >= 1; })) << client.last_error();
  EXPECT_NE(client.last_error().find("does not verify"), std::string::npos) << client.last_error();
  EXPECT_FALSE(client.connected());
  EXPECT_EQ(seen.ups, 0);
  EXPECT_GE(hrtc.server().stats().auth_failed, 1u);
  EXPECT_FALSE(hrtc.server().stats().client_connected);
  tv::VeLinkClientConfig none = client_config(hrtc.port());
  none.secret.reset();
  EXPECT_THROW(tv::VeLinkClient(none, seen.on_status()), telementor::InvalidArgument);
}

TEST(VeLinkClient, ReconnectsAfterItRestartsAndAfterTheHrtcRestarts) {
  auto hrtc = std::make_unique<FakeHrtc>();
  const std::uint16_t port = hrtc->port();
  {
    Seen first;
    tv::VeLinkClient client(client_config(port), first.on_status(), first.on_connection());
    client.start();
    ASSERT_TRUE(soon([&] { return first.statuses > 5; }));
  }  // the VE station goes away...
  ASSERT_TRUE(soon([&] { return !hrtc->server().stats().client_connected; }));
  Seen seen;
  tv::VeLinkClient client(client_config(port), seen.on_status(), seen.on_connection());
  client.start();  // ...and comes back
  ASSERT_TRUE(soon([&] { return seen.statuses > 5; }));
  EXPECT_EQ(hrtc->server().stats().connections_accepted, 2u);

  // Now the HRTC restarts on the same port; the client notices and finds it again.
  hrtc.reset();
  ASSERT_TRUE(soon([&] { return !client.connected(); }));
  EXPECT_TRUE(soon([&] { return seen.downs == 1; }));
  hrtc = std::make_unique<FakeHrtc>(port);
  const std::uint64_t before = seen.statuses;
  ASSERT_TRUE(soon([&] { return seen.statuses > before + 5; }));
  EXPECT_TRUE(client.connected());
  EXPECT_EQ(seen.ups, 2);
  const tv::VeLinkClientStats st = client.stats();
  EXPECT_EQ(st.connections, 2u);
  EXPECT_GE(st.disconnects, 1u);
  // Commands work on the new connection.
  tp::VeCommand stop;
  stop.mutable_stop_mentoring();
  EXPECT_EQ(round_trip(client, stop).result(), tp::VE_RESULT_OK);
}
