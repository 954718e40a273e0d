// VeLinkServer against a fake VE station (raw socket + the frame codec); the real
// VeLinkClient against it is ve_link_client_test.cpp. Waits are bounded polls on counters,
// never timing assertions.
#include "telementor/error.hpp"
#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/frame_codec.hpp>
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_server.hpp>
#include "telementor/security/challenge.hpp"

#include <utility>
#include <boost/asio.hpp>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <functional>
#include <iostream>
#include <optional>
#include <thread>

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;
namespace asio = boost::asio;
using asio::ip::tcp;
using namespace std::chrono_literals;

namespace {

namespace sec = telementor::security;

sec::SessionKey site_key(std::uint8_t fill = 7) {
  std::array<std::uint8_t, sec::kKeyBytes> b{};
  b.fill(fill);
  return sec::SessionKey(b);
}

// Resident set of this process (the server runs in it), kB, from /proc/self/status.
long rss_kb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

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

  // False once the server has closed the connection (a refused client may still write).
  bool send_raw(const std::vector<std::uint8_t>& bytes) {
    boost::system::error_code ec;
    asio::write(socket_, asio::buffer(bytes), ec);
    return !ec;
  }

  void send(tv::FrameType type, const google::protobuf::MessageLite& m) {
    std::vector<std::uint8_t> bytes;
    ASSERT_TRUE(tv::append_frame(type, m, bytes));
    (void)send_raw(bytes);
  }

  // The whole handshake as the real station does it: hello, then the proof of `key` over
  // the server's challenge (unless prove is false). A refusal instead of the challenge is
  // left for read().
  void hello(std::uint32_t version = tv::kProtocolVersion, tp::VeRole role = tp::VE_ROLE_MENTOR,
             const sec::SessionKey& key = site_key(), bool prove = true) {
    tp::VeHello h;
    h.set_protocol_version(version);
    h.set_station_name("fake");
    h.set_role(role);
    const sec::Nonce mine = sec::random_nonce();
    h.set_client_nonce(mine.data(), mine.size());
    send(tv::FrameType::hello, h);
    auto f = read();
    if (!f) return;
    if (f->first != tv::FrameType::challenge) {
      stash_ = std::move(f);
      return;
    }
    tp::VeChallenge ch;
    ASSERT_TRUE(ch.ParseFromArray(f->second.data(), static_cast<int>(f->second.size())));
    ASSERT_EQ(ch.server_nonce().size(), sec::kNonceBytes);
    if (!prove) return;
    sec::Nonce theirs{};
    std::copy(ch.server_nonce().begin(), ch.server_nonce().end(), theirs.begin());
    const sec::Proof p =
        sec::challenge_proof(key, sec::ProofSide::client, static_cast<std::uint8_t>(ch.hrtc_role()), mine, theirs);
    tp::VeAuth a;
    a.set_client_proof(p.data(), p.size());
    send(tv::FrameType::auth, a);
  }

  // Next frame, or nullopt on timeout / EOF (closed() tells which).
  std::optional<std::pair<tv::FrameType, std::vector<std::uint8_t>>> read(std::chrono::milliseconds limit = 3000ms) {
    if (stash_) return std::exchange(stash_, std::nullopt);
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
        if (ec) closed_ = closed_ || ec != asio::error::operation_aborted;  // a cancelled read is our own timeout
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
  std::optional<std::pair<tv::FrameType, std::vector<std::uint8_t>>> stash_;
};

tv::VeLinkServerConfig base_config() {
  tv::VeLinkServerConfig c;
  c.role = telementor::core::Role::mentor;
  c.limits.kp_max_n_mm = 2.0;
  c.limits.kd_max_n_s_mm = 0.01;
  c.command_timeout = 300ms;
  c.secret = site_key();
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
              if (c.kind == tv::CommandKind::stop_mentoring) ++stops;
              ++seen;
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
  std::atomic<int> stops{0}, seen{0};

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
    EXPECT_NE(ack->reason().find("protocol version 3 not supported"), std::string::npos) << ack->reason();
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

// ---- The VE channel against other local processes (issue 19) ------------------------

namespace {

tp::VeCommand gains_command(std::uint32_t id, double kp) {
  tp::VeCommand c;
  c.set_command_id(id);
  c.mutable_set_gains()->set_kp_n_mm(kp);
  c.mutable_set_gains()->set_kd_n_s_mm(0.005);
  return c;
}

tp::VeCommand stop_command(std::uint32_t id) {
  tp::VeCommand c;
  c.set_command_id(id);
  c.mutable_stop_mentoring();
  return c;
}

}  // namespace

TEST(VeLinkServerAuth, ARawClientWithoutTheKeyCannotChangeGainsOrStopTheSession) {
  tv::VeLinkServer server(base_config());
  server.start();
  FakeHrtc hrtc(server);
  {  // No handshake at all: the command is the first frame.
    FakeVe raw(server.port());
    raw.send(tv::FrameType::command, gains_command(1, 1.0));
    raw.send(tv::FrameType::command, stop_command(2));
    EXPECT_TRUE(raw.wait_closed());
  }
  {  // A hello, then commands instead of the proof.
    FakeVe raw(server.port());
    raw.hello(tv::kProtocolVersion, tp::VE_ROLE_MENTOR, site_key(), /*prove=*/false);
    raw.send(tv::FrameType::command, gains_command(3, 1.0));
    raw.send(tv::FrameType::command, stop_command(4));
    EXPECT_TRUE(raw.wait_closed());
  }
  {  // A proof made with another key.
    FakeVe raw(server.port());
    raw.hello(tv::kProtocolVersion, tp::VE_ROLE_MENTOR, site_key(9));
    auto ack = raw.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
    ASSERT_TRUE(ack);
    EXPECT_FALSE(ack->accepted());
    EXPECT_NE(ack->reason().find("does not verify"), std::string::npos) << ack->reason();
    EXPECT_TRUE(ack->server_proof().empty());
    raw.send(tv::FrameType::command, gains_command(5, 1.0));
    raw.send(tv::FrameType::command, stop_command(6));
    EXPECT_TRUE(raw.wait_closed());
  }
  {  // An old station speaking version 1 (no proof) is refused, not served.
    FakeVe raw(server.port());
    raw.hello(1);
    auto ack = raw.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
    ASSERT_TRUE(ack);
    EXPECT_FALSE(ack->accepted());
    raw.send(tv::FrameType::command, stop_command(7));
    EXPECT_TRUE(raw.wait_closed());
  }
  // The real station, with the key, is served: the HRTC then sees exactly its commands.
  FakeVe ve(server.port());
  ve.hello();
  auto ack = ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack);
  ASSERT_TRUE(ack);
  ASSERT_TRUE(ack->accepted()) << ack->reason();
  EXPECT_EQ(command(ve, gains_command(10, 0.5)).result(), tp::VE_RESULT_OK);
  const auto s = server.stats();
  EXPECT_EQ(s.commands_received, 1u);
  EXPECT_EQ(s.auth_failed, 1u);
  EXPECT_EQ(s.handshakes_failed, 4u);
  EXPECT_EQ(hrtc.seen.load(), 1);
  EXPECT_EQ(hrtc.stops.load(), 0);
  EXPECT_DOUBLE_EQ(hrtc.last_kp.load(), 0.5);
}

TEST(VeLinkServerAuth, UnauthenticatedConnectionsNeverDisconnectTheRealStationAndTimeOut) {
  auto cfg = base_config();
  cfg.handshake_timeout = 200ms;
  cfg.max_pending_connections = 3;
  tv::VeLinkServer server(cfg);
  server.start();
  FakeVe ve(server.port());
  ve.hello();
  ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  ASSERT_TRUE(wait_until([&] { return server.stats().client_connected; }));
  // Five bare connects (the campaign's five disconnects), then two that say hello and stall,
  // one with a wrong key: more than max_pending_connections at once.
  std::vector<std::unique_ptr<FakeVe>> raws;
  for (int i = 0; i < 5; ++i) raws.push_back(std::make_unique<FakeVe>(server.port()));
  raws.push_back(std::make_unique<FakeVe>(server.port()));
  raws.back()->hello(tv::kProtocolVersion, tp::VE_ROLE_MENTOR, site_key(), /*prove=*/false);
  raws.push_back(std::make_unique<FakeVe>(server.port()));
  raws.back()->hello(tv::kProtocolVersion, tp::VE_ROLE_MENTOR, site_key(3));
  for (auto& r : raws) EXPECT_TRUE(r->wait_closed(2000ms));  // timeout, eviction or refusal
  const auto s = server.stats();
  std::cout << "accepted " << s.connections_accepted << ", handshakes failed " << s.handshakes_failed << ", evicted "
            << s.pending_evicted << ", bad proofs " << s.auth_failed << "; last: " << server.last_error() << "\n";
  EXPECT_EQ(s.connections_replaced, 0u);
  EXPECT_TRUE(s.client_connected);
  EXPECT_EQ(s.connections_accepted, 8u);
  EXPECT_EQ(s.handshakes_failed, 7u);
  EXPECT_GE(s.pending_evicted, 1u);
  // The station still gets every status frame.
  for (std::uint64_t i = 1; i <= 3; ++i) {
    ASSERT_TRUE(server.publish_status(snapshot(i, static_cast<std::int64_t>(i) * 10'000'000)));
    auto st = ve.read_as<tp::VeStatus>(tv::FrameType::status);
    ASSERT_TRUE(st);
    EXPECT_EQ(st->seq(), i);
  }
}

TEST(VeLinkServerAuth, AStationThatDoesNotReadIsClosedWithItsQueueBounded) {
  auto cfg = base_config();
  cfg.socket_send_buffer_bytes = 4096;
  cfg.status_rate_hz = 1000.0;
  tv::VeLinkServer server(cfg);
  server.start();
  FakeHrtc hrtc(server);
  FakeVe ve(server.port(), /*rcvbuf=*/4096);
  ve.hello();
  ASSERT_TRUE(ve.read_as<tp::VeHelloAck>(tv::FrameType::hello_ack));
  ASSERT_TRUE(wait_until([&] { return server.stats().client_connected; }));
  // It sends commands (each earns a reply) and statuses flow, and it never reads again.
  std::vector<std::uint8_t> burst;
  for (std::uint32_t id = 100; id < 100 + 20000; ++id) {
    ASSERT_TRUE(tv::append_frame(tv::FrameType::command, stop_command(id), burst));
  }
  const long rss_before = rss_kb();
  std::atomic<long> rss_during{0};
  std::atomic<bool> sampling{true};
  std::thread sampler([&] {
    while (sampling) {
      rss_during = std::max(rss_during.load(), rss_kb());
      std::this_thread::sleep_for(1ms);
    }
  });
  std::thread writer([&] { (void)ve.send_raw(burst); });  // false once the server closed it
  for (std::uint64_t i = 1; i <= 20000 && server.stats().slow_clients_closed == 0; ++i) {
    (void)server.publish_status(snapshot(i, static_cast<std::int64_t>(i) * 1'000'000));
    if (i % 4 == 0) std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(wait_until([&] { return server.stats().slow_clients_closed == 1; }));
  writer.join();
  sampling = false;
  sampler.join();
  EXPECT_FALSE(server.stats().client_connected);
  EXPECT_NE(server.last_error().find("not reading"), std::string::npos) << server.last_error();
  std::this_thread::sleep_for(50ms);
  const long rss_after = rss_kb();
  const auto s = server.stats();
  std::cout << "non-reading VE station: RSS before " << rss_before << " kB, during (max) " << rss_during.load() << " kB, after "
            << rss_after << " kB; commands received " << s.commands_received << ", replies queued " << s.replies_sent
            << ", status dropped " << s.status_dropped << "\n";
  // Bounded: the queue holds at most outbound_queue_frames frames of < 1 kB each; the
  // campaign saw 12 MB grow. 2 MB leaves room for the allocator and the test's own burst.
  // Under ASan every block carries redzones and freed ones sit in its quarantine, so the same
  // bounded queue takes about twice the resident memory (CI saw 2204 kB there).
#ifdef TELEMENTOR_SANITIZE_ADDRESS
  constexpr long kBoundKb = 4096;
#else
  constexpr long kBoundKb = 2048;
#endif
  EXPECT_LT(rss_during.load() - rss_before, kBoundKb);
  EXPECT_LT(rss_after - rss_before, kBoundKb);
  EXPECT_LE(s.replies_sent, s.commands_received);
}
