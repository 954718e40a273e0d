// VeLinkServer against a fake VE station (raw socket + the frame codec); the real
// VeLinkClient against it is ve_link_client_test.cpp. Waits are bounded polls on counters,
// never timing assertions.
#include "telementor/error.hpp"
#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/frame_codec.hpp>
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_server.hpp>

#include <utility>
#include <boost/asio.hpp>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <optional>
#include <thread>

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;
namespace asio = boost::asio;
using asio::ip::tcp;
using namespace std::chrono_literals;

namespace {

bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds limit = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}

// A VE station reduced to a socket and the codec, so the tests see the wire.
class FakeVe {
 public:
  explicit FakeVe(std::uint16_t port, int rcvbuf = 0, asio::ip::address host = asio::ip::address_v4::loopback())
      : socket_(io_) {
    socket_.open(host.is_v4() ? tcp::v4() : tcp::v6());
    if (rcvbuf > 0) socket_.set_option(asio::socket_base::receive_buffer_size(rcvbuf));
    socket_.connect(tcp::endpoint(host, port));
  }

  void send_raw(const std::vector<std::uint8_t>& bytes) { asio::write(socket_, asio::buffer(bytes)); }

  void send(tv::FrameType type, const google::protobuf::MessageLite& m) {
    std::vector<std::uint8_t> bytes;
    ASSERT_TRUE(tv::append_frame(type, m, bytes));
    send_raw(bytes);
  }

  void hello(std::uint32_t version = tv::kProtocolVersion, tp::VeRole role = tp::VE_ROLE_MENTOR) {
    tp::VeHello h;
    h.set_protocol_version(version);
    h.set_station_name("fake");
    h.set_role(role);
    send(tv::FrameType::hello, h);
  }

  // Next frame, or nullopt on timeout / EOF (closed() tells which).
  std::optional<std::pair<tv::FrameType, std::vector<std::uint8_t>>> read(std::chrono::milliseconds limit = 3000ms) {
    const auto end = std::chrono::steady_clock::now() + limit;
    for (;;) {
      tv::Frame f;
      const auto r = decoder_.next(f);
      if (r == tv::FrameDecoder::Result::frame)
        return std::make_pair(f.type, std::vector<std::uint8_t>(f.payload.begin(), f.payload.end()));
      if (r == tv::FrameDecoder::Result::error || closed_ || std::chrono::steady_clock::now() >= end) return std::nullopt;
      bool done = false;
      socket_.async_read_some(asio::buffer(buf_), [&](boost::system::error_code ec, std::size_t n) {
        done = true;
        if (ec) closed_ = true;
        else decoder_.feed(std::span<const std::uint8_t>(buf_.data(), n));
      });
      io_.restart();
      io_.run_for(end - std::chrono::steady_clock::now());
      if (!done) {
        socket_.cancel();
        io_.restart();
        io_.run();
        return std::nullopt;
      }
    }
  }

  template <class M>
  std::optional<M> read_as(tv::FrameType want, std::chrono::milliseconds limit = 3000ms) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      auto f = read(std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()));
      if (!f) return std::nullopt;
      if (f->first != want) continue;
      M m;
      if (!m.ParseFromArray(f->second.data(), static_cast<int>(f->second.size()))) return std::nullopt;
      return m;
    }
    return std::nullopt;
  }

  // True once the server closed the connection.
  bool wait_closed(std::chrono::milliseconds limit = 3000ms) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (!closed_ && std::chrono::steady_clock::now() < end) (void)read(50ms);
    return closed_;
  }

 private:
  asio::io_context io_;
  tcp::socket socket_;
  tv::FrameDecoder decoder_;
  std::array<std::uint8_t, 4096> buf_{};
  bool closed_ = false;
};

tv::VeLinkServerConfig base_config() {
  tv::VeLinkServerConfig c;
  c.role = telementor::core::Role::mentor;
  c.limits.kp_max_n_mm = 2.0;
  c.limits.kd_max_n_s_mm = 0.01;
  c.command_timeout = 300ms;
  return c;
}

tv::StatusSnapshot snapshot(std::uint64_t seq, std::int64_t t_ns) {
  tv::StatusSnapshot s;
  s.seq = seq;
  s.hrtc_time_ns = t_ns;
  s.role = telementor::core::Role::mentor;
  s.local.position_mm = {static_cast<double>(seq), 0.0, 0.0};
  s.link_status = telementor::core::LinkState::up;
  return s;
}

// Plays the HRTC's consumer side: answers commands like a servo thread would.
class FakeHrtc {
 public:
  explicit FakeHrtc(tv::VeLinkServer& server, std::uint32_t ignore_id = 0)
      : thread_([this, &server, ignore_id] {
          while (!stop_) {
            tv::Command c;
            while (server.poll_command(c)) {
              if (c.id == ignore_id) continue;  // never answered: the server must time it out
              tv::CommandResult r = tv::CommandResult::ok;
              if (c.kind == tv::CommandKind::stop_mentoring && !mentoring_) r = tv::CommandResult::rejected;
              if (c.kind == tv::CommandKind::start_mentoring) mentoring_ = true;
              if (c.kind == tv::CommandKind::set_gains) last_kp = c.kp_n_mm;
              server.reply(c.id, r);
            }
            std::this_thread::sleep_for(1ms);
          }
        }) {}
  ~FakeHrtc() {
    stop_ = true;
    thread_.join();
  }
  std::atomic<double> last_kp{0.0};

 private:
  std::atomic<bool> stop_{false};
  bool mentoring_ = false;
  std::thread thread_;
};

tp::VeCommandReply command(FakeVe& ve, tp::VeCommand c) {
  ve.send(tv::FrameType::command, c);
  auto r = ve.read_as<tp::VeCommandReply>(tv::FrameType::command_reply);
  EXPECT_TRUE(r.has_value());
  return r.value_or(tp::VeCommandReply{});
}

}  // namespace

TEST(VeLinkServer, HandshakeThenStatusFlows) {
  tv::VeLinkServer server(base_config());
  server.start();
  FakeVe ve(server.port());
  ve.hello();
  auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
  ASSERT_TRUE(ack);
  EXPECT_TRUE(ack->accepted()) << ack->reason();
  EXPECT_EQ(ack->protocol_version(), tv::kProtocolVersion);
  EXPECT_DOUBLE_EQ(ack->kp_max_n_mm(), 2.0);
  ASSERT_TRUE(wait_until([&] { return server.stats().client_connected; }));
  for (std::uint64_t i = 1; i <= 5; ++i) {
    ASSERT_TRUE(server.publish_status(snapshot(i, static_cast<std::int64_t>(i) * 10'000'000)));
    auto st = ve.read_as<tp::VeStatus>(tv::FrameType::status);
    ASSERT_TRUE(st);
    EXPECT_EQ(st->seq(), i);
    EXPECT_DOUBLE_EQ(st->local().position_mm().x(), static_cast<double>(i));
    EXPECT_EQ(st->link_status(), tp::VE_LINK_UP);
  }
}

TEST(VeLinkServer, FeedFasterThanStatusRateIsDecimated) {
  auto cfg = base_config();
  cfg.status_rate_hz = 100.0;
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port());
  ve.hello();
  ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  ASSERT_TRUE(wait_until([&] { return server.stats().client_connected; }));
  // 1 kHz of servo-time snapshots (pushed as fast as possible): 100 ms of HRTC time.
  for (std::uint64_t i = 0; i < 100; ++i) ASSERT_TRUE(server.publish_status(snapshot(i, static_cast<std::int64_t>(i) * 1'000'000)));
  std::vector<std::uint64_t> seqs;
  while (auto st = ve.read_as<tp::VeStatus>(tv::FrameType::status, 300ms)) seqs.push_back(st->seq());
  ASSERT_EQ(seqs.size(), 10u);  // one per 10 ms of the snapshots' own time line
  for (std::size_t k = 0; k < seqs.size(); ++k) EXPECT_EQ(seqs[k], k * 10);
}

TEST(VeLinkServer, CommandsAreAnsweredWithAckOrError) {
  tv::VeLinkServer server(base_config());
  server.start();
  FakeHrtc hrtc(server, /*ignore_id=*/77);
  FakeVe ve(server.port());
  ve.hello();
  ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));

  tp::VeCommand stop;
  stop.set_command_id(1);
  stop.mutable_stop_mentoring();
  EXPECT_EQ(command(ve, stop).result(), tp::VE_RESULT_REJECTED);  // the HRTC's own decision

  tp::VeCommand start;
  start.set_command_id(2);
  start.mutable_start_mentoring();
  auto r = command(ve, start);
  EXPECT_EQ(r.command_id(), 2u);
  EXPECT_EQ(r.result(), tp::VE_RESULT_OK);

  tp::VeCommand gains;
  gains.set_command_id(3);
  gains.mutable_set_gains()->set_kp_n_mm(1.5);
  gains.mutable_set_gains()->set_kd_n_s_mm(0.005);
  EXPECT_EQ(command(ve, gains).result(), tp::VE_RESULT_OK);
  EXPECT_DOUBLE_EQ(hrtc.last_kp.load(), 1.5);

  gains.set_command_id(4);
  gains.mutable_set_gains()->set_kp_n_mm(2.5);  // limit is 2
  r = command(ve, gains);
  EXPECT_EQ(r.result(), tp::VE_RESULT_OUT_OF_LIMITS);
  EXPECT_NE(r.message().find("kp 2.5 N/mm outside [0, 2]"), std::string::npos) << r.message();
  EXPECT_DOUBLE_EQ(hrtc.last_kp.load(), 1.5);  // never reached the HRTC

  gains.set_command_id(5);
  gains.mutable_set_gains()->set_kp_n_mm(std::nan(""));
  EXPECT_EQ(command(ve, gains).result(), tp::VE_RESULT_OUT_OF_LIMITS);

  tp::VeCommand pred;
  pred.set_command_id(6);
  pred.mutable_set_predictor()->set_predictor(tp::VE_PREDICTOR_UNSPECIFIED);
  EXPECT_EQ(command(ve, pred).result(), tp::VE_RESULT_INVALID);
  pred.set_command_id(7);
  pred.mutable_set_predictor()->set_predictor(tp::VE_PREDICTOR_KF4);
  EXPECT_EQ(command(ve, pred).result(), tp::VE_RESULT_OK);

  tp::VeCommand empty;
  empty.set_command_id(8);
  EXPECT_EQ(command(ve, empty).result(), tp::VE_RESULT_INVALID);

  tp::VeCommand ignored;
  ignored.set_command_id(77);
  ignored.mutable_start_mentoring();
  r = command(ve, ignored);
  EXPECT_EQ(r.result(), tp::VE_RESULT_TIMEOUT);
  EXPECT_EQ(server.stats().commands_timed_out, 1u);
  EXPECT_EQ(server.stats().commands_rejected, 4u);
}

TEST(VeLinkServer, RefusesWrongVersionAndWrongRole) {
  tv::VeLinkServer server(base_config());
  server.start();
  {
    FakeVe ve(server.port());
    ve.hello(tv::kProtocolVersion + 1);
    auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
    ASSERT_TRUE(ack);
    EXPECT_FALSE(ack->accepted());
    EXPECT_NE(ack->reason().find("protocol version 2 not supported"), std::string::npos) << ack->reason();
    EXPECT_TRUE(ve.wait_closed());
  }
  {
    FakeVe ve(server.port());
    ve.hello(tv::kProtocolVersion, tp::VE_ROLE_TRAINEE);
    auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
    ASSERT_TRUE(ack);
    EXPECT_FALSE(ack->accepted());
    EXPECT_NE(ack->reason().find("configured as trainee but this HRTC is the mentor"), std::string::npos) << ack->reason();
    EXPECT_TRUE(ve.wait_closed());
  }
  EXPECT_EQ(server.stats().handshakes_failed, 2u);
}

TEST(VeLinkServer, GarbageClosesTheConnectionAndTheServerCarriesOn) {
  tv::VeLinkServer server(base_config());
  server.start();
  {
    FakeVe ve(server.port());
    ve.hello();
    ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
    ve.send_raw({'G', 'E', 'T', ' ', '/', '\r', '\n'});
    EXPECT_TRUE(ve.wait_closed());
    EXPECT_TRUE(wait_until([&] { return server.stats().protocol_errors == 1; }));
    EXPECT_NE(server.last_error().find("bad frame magic"), std::string::npos) << server.last_error();
  }
  {
    FakeVe ve(server.port());
    ve.send_raw({'T', 'M', 1, 0, 0x7F, 0, 0, 0});  // a 2 GB hello
    EXPECT_TRUE(ve.wait_closed());
    EXPECT_NE(server.last_error().find("exceeds the limit"), std::string::npos) << server.last_error();
  }
  FakeVe ve(server.port());
  ve.hello();
  auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
  ASSERT_TRUE(ack);
  EXPECT_TRUE(ack->accepted());
}

TEST(VeLinkServer, SlowVeStationNeverBlocksTheFeederAndDropsAreCounted) {
  auto cfg = base_config();
  cfg.status_rate_hz = 1000.0;
  cfg.outbound_queue_frames = 8;
  cfg.socket_send_buffer_bytes = 4096;
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port(), /*rcvbuf=*/4096);
  ve.hello();
  ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  ASSERT_TRUE(wait_until([&] { return server.stats().client_connected; }));
  // The VE station stops reading; the feeder carries on at ~1 kHz.
  constexpr std::uint64_t kN = 1200;
  std::uint64_t refused = 0;
  for (std::uint64_t i = 1; i <= kN; ++i) {
    if (!server.publish_status(snapshot(i, static_cast<std::int64_t>(i) * 1'000'000))) ++refused;
    if (i % 4 == 0) std::this_thread::sleep_for(2ms);
  }
  EXPECT_EQ(refused, 0u);
  EXPECT_TRUE(wait_until([&] { return server.stats().status_published == kN; }));
  ASSERT_TRUE(wait_until([&] { return server.stats().status_dropped > 0; }));
  const auto s = server.stats();
  EXPECT_EQ(s.status_feed_overflow, 0u);
  EXPECT_LT(s.status_sent, kN);
  // The station catches up: it sees the newest snapshot, and the drop counter travels with it.
  std::uint64_t last = 0, dropped_seen = 0;
  while (auto st = ve.read_as<tp::VeStatus>(tv::FrameType::status, 500ms)) {
    last = st->seq();
    dropped_seen = st->status_dropped();
  }
  EXPECT_EQ(last, kN);
  EXPECT_GT(dropped_seen, 0u);
  EXPECT_TRUE(server.stats().client_connected);
}

TEST(VeLinkServer, RefusesPeersOutsideTheAllowList) {
  auto cfg = base_config();
  cfg.allowed_peers = {"10.9.8.7"};
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port());
  EXPECT_TRUE(ve.wait_closed());
  EXPECT_TRUE(wait_until([&] { return server.stats().connections_refused == 1; }));
  EXPECT_EQ(server.stats().connections_accepted, 0u);
}

TEST(VeLinkServer, ConfigValidationNamesTheField) {
  auto cfg = base_config();
  cfg.status_rate_hz = 0;
  EXPECT_THROW({ tv::VeLinkServer s(cfg); }, telementor::InvalidArgument);
  cfg = base_config();
  cfg.bind_address = "localhost:80";
  try {
    cfg.validate();
    FAIL();
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("bind_address"), std::string::npos);
  }
  cfg = base_config();
  cfg.limits.kp_min_n_mm = 3.0;  // above kp_max
  EXPECT_THROW(cfg.validate(), telementor::InvalidArgument);
}

TEST(VeLinkServer, NewConnectionReplacesTheOldOne) {
  tv::VeLinkServer server(base_config());
  server.start();
  FakeVe first(server.port());
  first.hello();
  ASSERT_TRUE(first.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  FakeVe second(server.port());
  second.hello();
  ASSERT_TRUE(second.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  EXPECT_TRUE(first.wait_closed());
  EXPECT_EQ(server.stats().connections_replaced, 1u);
  ASSERT_TRUE(server.publish_status(snapshot(1, 1)));
  EXPECT_TRUE(second.read_as<tp::VeStatus>(tv::FrameType::status));
}

TEST(VeLinkServer, AllowListTakesAddressesAndNetworks) {
  // The parsing itself is core::AddressAllowList's (tests/core/allow_list_test.cpp).
  auto cfg = base_config();
  cfg.allowed_peers = {"127.0.0.0/8", "10.0.0.1/8"};
  try {
    cfg.validate();
    FAIL();
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "VeLinkServerConfig: allowed_peers[1] '10.0.0.1/8': host bits set; did you mean 10.0.0.0/8?");
  }
  // A listed loopback network lets the local VE station in.
  cfg.allowed_peers = {"127.0.0.0/8"};
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port());
  ve.hello();
  auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
  ASSERT_TRUE(ack);
  EXPECT_TRUE(ack->accepted());
}

TEST(VeLinkServer, Ipv6LoopbackIsAllowedByDefaultAndRefusedByAnIpv4OnlyList) {
  auto cfg = base_config();
  cfg.bind_address = "::1";
  {
    tv::VeLinkServer server(cfg);
    server.start();
    FakeVe ve(server.port(), 0, asio::ip::address_v6::loopback());
    ve.hello();
    auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
    ASSERT_TRUE(ack);
    EXPECT_TRUE(ack->accepted());
  }
  cfg.allowed_peers = {"127.0.0.0/8"};
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port(), 0, asio::ip::address_v6::loopback());
  EXPECT_TRUE(ve.wait_closed());
  EXPECT_TRUE(wait_until([&] { return server.stats().connections_refused == 1; }));
  EXPECT_NE(server.last_error().find("refused VE connection from ::1"), std::string::npos) << server.last_error();
}
