// The web page server on 127.0.0.1 with a Beast client in the test: access rules, command
// rights, and a page that stops reading (frames dropped for it, counted, then closed).
#include <utility>  // before Asio: GCC 12 + Boost 1.74 need std::exchange declared first

#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_station/web_frame.hpp>
#include <telementor/ve_station/web_server.hpp>
#include <telementor/ve_station/web_station.hpp>

#include "telementor/error.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <mutex>
#include <vector>
#include <fstream>
#include <thread>

namespace tv = telementor::ve_station;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

// A page directory with the four files the server serves.
std::string page_dir() {
  const auto dir = std::filesystem::path(TELEMENTOR_BINARY_DIR) / "tests/ve_station/web_server_test_page";
  std::filesystem::create_directories(dir);
  for (const char* f : {"index.html", "app.js", "style.css", "three.module.js"})
    std::ofstream(dir / f) << "// " << f << "\n";
  return dir.string();
}

struct Fixture {
  explicit Fixture(tv::WebServerConfig c, std::string frame = std::string(2000, 'x')) {
    c.root = page_dir();
    server = std::make_unique<tv::WebServer>(
        std::move(c), [frame] { return "{\"type\":\"frame\",\"pad\":\"" + frame + "\"}"; },
        [this](const std::string& line, std::function<void(const std::string&)> reply) -> std::string {
          ++commands;
          if (line == "bad") return "unknown command 'bad'";
          reply("'" + line + "': ok");
          return "";
        });
    server->start();
  }
  std::unique_ptr<tv::WebServer> server;
  std::atomic<int> commands{0};
};

websocket::stream<tcp::socket> open_ws(asio::io_context& ioc, std::uint16_t port, const std::string& target) {
  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), port});
  ws.handshake("127.0.0.1:" + std::to_string(port), target);
  return ws;
}

nlohmann::json read_json(websocket::stream<tcp::socket>& ws) {
  beast::flat_buffer b;
  ws.read(b);
  return nlohmann::json::parse(beast::buffers_to_string(b.data()));
}

// Reads until a message of `type` arrives (frames come in between).
nlohmann::json read_until(websocket::stream<tcp::socket>& ws, const std::string& type) {
  for (int i = 0; i < 1000; ++i) {
    auto j = read_json(ws);
    if (j["type"] == type) return j;
  }
  ADD_FAILURE() << "no " << type;
  return {};
}

}  // namespace

TEST(WebServer, ARefusedOrMissingSetupIsAClearError) {
  tv::WebServerConfig c;
  c.root = page_dir();
  c.address = "0.0.0.0";
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);  // not loopback, no allow-list
  c.allowed_peers = telementor::core::AddressAllowList::from_strings({"10.0.0.0/8"});
  EXPECT_NO_THROW(c.validate());
  c.address = "localhost";
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);  // a literal is required
  c.address = "127.0.0.1";
  c.frame_rate_hz = 10;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.frame_rate_hz = 60;
  c.root = "/nonexistent";
  EXPECT_THROW(tv::WebServer(c, [] { return std::string(); }, [](auto&&, auto&&) { return std::string(); }),
               telementor::IoError);
  EXPECT_EQ(tv::parse_listen_address("127.0.0.1:8080"), (std::pair<std::string, std::uint16_t>{"127.0.0.1", 8080}));
  EXPECT_EQ(tv::parse_listen_address("[::1]:0"), (std::pair<std::string, std::uint16_t>{"::1", 0}));
  for (const char* bad : {"127.0.0.1", "127.0.0.1:70000", "host:80", ":80", "127.0.0.1:8x", "[::1]80"})
    EXPECT_THROW((void)tv::parse_listen_address(bad), telementor::UsageError) << bad;
}

TEST(WebServer, CommandsNeedTheTokenAndAnObserverTakesNone) {
  tv::WebServerConfig c;
  c.token = "0123456789abcdef0123456789abcdef";
  Fixture f(c);
  asio::io_context ioc;
  const auto port = f.server->port();
  EXPECT_EQ(f.server->url(true), "http://127.0.0.1:" + std::to_string(port) + "/?token=" + c.token);

  auto with = open_ws(ioc, port, "/ws?token=" + c.token);
  EXPECT_EQ(read_until(with, "hello")["commands"], true);
  with.write(asio::buffer(std::string(R"({"type":"command","id":7,"line":"predictor kf4"})")));
  auto r = read_until(with, "reply");
  EXPECT_EQ(r["id"], 7);
  EXPECT_EQ(r["ok"], true);
  with.write(asio::buffer(std::string(R"({"type":"command","id":8,"line":"bad"})")));
  r = read_until(with, "reply");
  EXPECT_EQ(r["ok"], false);
  EXPECT_NE(r["text"].get<std::string>().find("unknown command"), std::string::npos);
  EXPECT_EQ(f.commands.load(), 2);

  for (const std::string target : {"/ws", "/ws?token=0123456789abcdef0123456789abcdeX", "/ws?token="}) {
    auto without = open_ws(ioc, port, target);
    EXPECT_EQ(read_until(without, "hello")["commands"], false) << target;
    without.write(asio::buffer(std::string(R"({"type":"command","id":1,"line":"stop"})")));
    r = read_until(without, "reply");
    EXPECT_EQ(r["ok"], false);
    EXPECT_NE(r["text"].get<std::string>().find("read-only"), std::string::npos);
  }
  EXPECT_EQ(f.commands.load(), 2);  // the refused ones never reached the station

  tv::WebServerConfig oc;
  oc.commands = false;
  oc.token = c.token;
  Fixture observer(oc);
  auto obs = open_ws(ioc, observer.server->port(), "/ws?token=" + c.token);
  EXPECT_EQ(read_until(obs, "hello")["commands"], false);
  obs.write(asio::buffer(std::string(R"({"type":"command","id":2,"line":"start"})")));
  EXPECT_EQ(read_until(obs, "reply")["ok"], false);
  EXPECT_EQ(observer.commands.load(), 0);
  EXPECT_EQ(observer.server->url(true), observer.server->url(false));  // no token to hand out
}

TEST(WebServer, OnlyItsOwnFilesForLoopbackNamesAndNoCrossOriginSocket) {
  Fixture f(tv::WebServerConfig{});
  const auto port = f.server->port();
  asio::io_context ioc;
  auto get = [&](const std::string& target, const std::string& host) {
    tcp::socket s(ioc);
    s.connect({asio::ip::make_address("127.0.0.1"), port});
    http::request<http::empty_body> req{http::verb::get, target, 11};
    req.set(http::field::host, host);
    http::write(s, req);
    beast::flat_buffer b;
    http::response<http::string_body> res;
    http::read(s, b, res);
    return res;
  };
  const std::string host = "127.0.0.1:" + std::to_string(port);
  EXPECT_EQ(get("/", host).result(), http::status::ok);
  EXPECT_EQ(get("/app.js", host)[http::field::content_type], "text/javascript; charset=utf-8");
  EXPECT_EQ(get("/../../etc/passwd", host).result(), http::status::not_found);
  EXPECT_EQ(get("/", "evil.example:80").result(), http::status::misdirected_request);  // DNS rebinding
  EXPECT_EQ(get("/", "localhost:" + std::to_string(port)).result(), http::status::ok);

  websocket::stream<tcp::socket> ws(ioc);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), port});
  ws.set_option(websocket::stream_base::decorator(
      [](websocket::request_type& r) { r.set(http::field::origin, "http://evil.example"); }));
  EXPECT_THROW(ws.handshake(host, "/ws"), beast::system_error);
}

TEST(WebServer, APageThatStopsReadingHasFramesDroppedThenIsClosedAndOthersGoOn) {
  tv::WebServerConfig c;
  c.frame_rate_hz = 200;
  c.max_queued_frames = 4;
  c.stall_close_after = std::chrono::milliseconds(300);
  Fixture f(c, std::string(60000, 'y'));  // 60 kB frames fill the socket buffers quickly
  asio::io_context ioc;
  auto stalled = open_ws(ioc, f.server->port(), "/ws");
  // Shrink the stalled page's receive buffer, so the server's writes block soon.
  stalled.next_layer().set_option(asio::socket_base::receive_buffer_size(4096));
  auto reader = open_ws(ioc, f.server->port(), "/ws");
  (void)read_until(reader, "hello");
  // The reader keeps reading for 3 s while the other page reads nothing.
  std::uint64_t read = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (std::chrono::steady_clock::now() < until) {
    beast::flat_buffer b;
    reader.read(b);
    ++read;
  }
  const auto s = f.server->stats();
  EXPECT_GT(s.frames_dropped, 0u);
  EXPECT_EQ(s.clients_closed_slow, 1u);
  EXPECT_EQ(s.clients_now, 1u);  // the reader is still there
  EXPECT_GT(read, 200u);         // and got frames all along (200 Hz over 3 s, less the load)
}

TEST(WebServer, NewsGoesOutAtOnceButNeverFasterThanTheFrameRate) {
  using Clock = std::chrono::steady_clock;
  telementor::core::Doorbell bell;
  std::mutex m;
  std::vector<Clock::time_point> built;  // when each frame was built
  tv::WebServerConfig c;
  c.root = page_dir();
  c.frame_rate_hz = 30;  // a period of 33 ms: the timer alone would hold news up to that long
  c.news = &bell;
  tv::WebServer server(
      c,
      [&] {
        std::lock_guard lock(m);
        built.push_back(Clock::now());
        return std::string("{}");
      },
      [](const std::string&, std::function<void(const std::string&)>) { return std::string(); });
  server.start();
  auto frames_since = [&](Clock::time_point t) {
    std::lock_guard lock(m);
    return std::count_if(built.begin(), built.end(), [&](auto b) { return b >= t; });
  };
  // News every millisecond for 1 s: still at most 30 frames a second (+1 for the edges).
  const auto flood_start = Clock::now();
  while (Clock::now() < flood_start + std::chrono::seconds(1)) {
    bell.ring();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const auto flood_end = Clock::now();
  {
    std::lock_guard lock(m);
    const auto n = std::count_if(built.begin(), built.end(), [&](auto b) { return b >= flood_start && b < flood_end; });
    EXPECT_LE(n, 31) << "frames in 1 s of news at 1 kHz";
    EXPECT_GE(n, 10);
  }
  // News a period after the last frame: its frame follows at once, not at the next tick
  // (which, the scene being still otherwise, is a period later still).
  std::vector<double> delays_ms;
  for (int i = 0; i < 15; ++i) {
    Clock::time_point last;
    {
      std::lock_guard lock(m);
      last = built.back();
    }
    std::this_thread::sleep_until(last + std::chrono::milliseconds(40));
    const auto rung = Clock::now();
    bell.ring();
    while (frames_since(rung) == 0 && Clock::now() < rung + std::chrono::seconds(1))
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    std::lock_guard lock(m);
    const auto it = std::find_if(built.begin(), built.end(), [&](auto b) { return b >= rung; });
    ASSERT_NE(it, built.end());
    delays_ms.push_back(std::chrono::duration<double, std::milli>(*it - rung).count());
  }
  std::sort(delays_ms.begin(), delays_ms.end());
  EXPECT_LT(delays_ms[delays_ms.size() / 2], 8.0) << "median news-to-frame delay, ms (the timer: ~26 ms)";
  server.stop();
}

TEST(WebFrame, AFrameHasBothSitesTheHrtcAndTheSessionAsThePageReadsThem) {
  tv::SceneSnapshot s;
  tv::ParticipantView m;
  m.station_id = 1;
  m.pose.set_role(telementor::proto::VE_ROLE_MENTOR);
  m.pose.set_station_name("m");
  m.pose.mutable_tool()->mutable_position_mm()->set_x(12.5);
  m.pose.mutable_link()->set_td_max_ms(85);
  m.pose.set_link_status(telementor::proto::VE_LINK_UP);
  m.pose.set_predictor(telementor::proto::VE_PREDICTOR_KF4);
  m.local = true;
  s.participants.push_back(m);
  telementor::proto::VeStatus h;
  h.set_role(telementor::proto::VE_ROLE_MENTOR);
  h.mutable_predicted_remote()->mutable_position_mm()->set_y(-3);
  h.set_predictor(telementor::proto::VE_PREDICTOR_ADAPTIVE);
  s.hrtc = h;
  const auto j = tv::scene_frame_json(s, {"mentor", "m", false, true}, 9, 1234);
  EXPECT_EQ(j["type"], "frame");
  EXPECT_EQ(j["seq"], 9);
  ASSERT_EQ(j["participants"].size(), 1u);
  const auto& p = j["participants"][0];
  EXPECT_EQ(p["role"], "mentor");
  EXPECT_EQ(p["position_mm"][0], 12.5);
  EXPECT_EQ(p["link"]["td_max_ms"], 85.0);
  EXPECT_EQ(p["link_status"], "up");
  EXPECT_EQ(p["predictor"], "kf4");
  EXPECT_EQ(j["hrtc"]["predicted_remote_mm"][1], -3.0);
  EXPECT_EQ(j["hrtc"]["predictor"], "adaptive");
  EXPECT_TRUE(j["tracking_error_mm"].is_null());
  EXPECT_TRUE(j["session"]["mentor"].is_null());
  // An HRTC that does not report the remote as received (older than the field): null, so
  // the page knows to fall back rather than show a zero.
  EXPECT_TRUE(j["hrtc"]["received_remote_mm"].is_null());
  EXPECT_TRUE(j["hrtc"]["received_remote_age_ms"].is_null());
}

TEST(WebFrame, TheRemoteAsReceivedIsTheOneTheHrtcReportsThroughTheVeChannel) {
  // The HRTC's snapshot, through the VE channel's wire form, into the page's frame.
  telementor::ve_link::StatusSnapshot snap;
  snap.role = telementor::core::Role::trainee;
  snap.predicted_remote.position_mm = {10.0, 0.0, 0.0};
  snap.has_received_remote = true;
  snap.received_remote.position_mm = {7.0, 1.0, -2.0};
  snap.received_remote_age_ms = 31.5;
  telementor::proto::VeStatus wire;
  telementor::ve_link::to_proto(snap, wire);
  telementor::proto::VeStatus back;
  ASSERT_TRUE(back.ParseFromString(wire.SerializeAsString()));
  tv::SceneSnapshot s;
  s.hrtc = back;
  const auto j = tv::scene_frame_json(s, {"trainee", "t", false, true}, 1, 0);
  EXPECT_EQ(j["hrtc"]["received_remote_mm"], nlohmann::json::array({7.0, 1.0, -2.0}));
  EXPECT_EQ(j["hrtc"]["received_remote_age_ms"], 31.5);
  EXPECT_EQ(j["hrtc"]["predicted_remote_mm"][0], 10.0);
  // Not reported (no sample played out yet): absent on the wire, null on the page.
  snap.has_received_remote = false;
  telementor::ve_link::to_proto(snap, wire);
  EXPECT_FALSE(wire.has_received_remote());
}
