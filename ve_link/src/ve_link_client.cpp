#include "telementor/error.hpp"
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_client.hpp>
#include "telementor/security/challenge.hpp"

#include <utility>  // before Asio: GCC 12 + Boost 1.74 need std::exchange declared first
#include <boost/asio.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace telementor::ve_link {

namespace asio = boost::asio;
using asio::ip::tcp;
using SteadyTime = std::chrono::steady_clock;

void VeLinkClientConfig::validate() const {
  auto fail = [](const std::string& what) { throw InvalidArgument("VeLinkClientConfig: " + what); };
  if (host.empty()) fail("host must not be empty");
  if (port == 0) fail("port must be 1..65535");
  if (!secret) fail("secret is not set: the HRTC asks for proof of the site's key or VE token (docs/security.md)");
  if (retry_interval.count() <= 0) fail("retry_interval must be > 0 ms");
  if (handshake_timeout.count() <= 0) fail("handshake_timeout must be > 0 ms");
  if (silence_timeout.count() <= 0) fail("silence_timeout must be > 0 ms");
  if (command_timeout.count() <= 0) fail("command_timeout must be > 0 ms");
  if (max_payload_bytes < 1024) fail("max_payload_bytes must be >= 1024");
}

struct VeLinkClient::Impl {
  struct Pending {
    ReplyHandler handler;
    SteadyTime::time_point deadline;
  };

  Impl(VeLinkClientConfig c, StatusHandler s, ConnectionHandler h)
      : config(std::move(c)),
        on_status(std::move(s)),
        on_connection(std::move(h)),
        resolver(io),
        socket(io),
        retry_timer(io),
        watchdog(io),
        decoder(config.max_payload_bytes) {}

  VeLinkClientConfig config;
  StatusHandler on_status;
  ConnectionHandler on_connection;
  asio::io_context io;
  tcp::resolver resolver;
  tcp::socket socket;
  asio::steady_timer retry_timer;
  asio::steady_timer watchdog;
  FrameDecoder decoder;
  std::array<std::uint8_t, 8192> read_buf{};
  std::deque<std::vector<std::uint8_t>> outbound;
  bool writing = false;
  bool open = false;        // socket connected (maybe not handshaken)
  std::uint64_t generation = 0;  // bumps on every (re)connect so stale handlers bail out
  SteadyTime::time_point last_rx{};
  std::chrono::milliseconds effective_silence{2000};
  SteadyTime::time_point handshake_deadline{};
  std::map<std::uint32_t, Pending> pending;
  security::Nonce client_nonce{}, server_nonce{};
  bool challenged = false;
  std::uint8_t hrtc_role = 0;  // from the challenge: the role both proofs cover
  std::thread thread;
  std::atomic<bool> running{false};
  std::atomic<bool> up{false};
  std::atomic<std::uint32_t> next_id{1};
  std::atomic<std::uint64_t> connect_attempts{0}, connections{0}, disconnects{0}, status_received{0},
      protocol_errors{0}, auth_failed{0}, commands_sent{0}, replies_received{0};
  mutable std::mutex error_mutex;
  std::string last_error;

  void set_error(const std::string& e) {
    std::lock_guard lock(error_mutex);
    last_error = e;
  }

  void connect() {
    connect_attempts.fetch_add(1, std::memory_order_relaxed);
    const auto gen = ++generation;
    resolver.async_resolve(config.host, std::to_string(config.port),
                           [this, gen](boost::system::error_code ec, tcp::resolver::results_type results) {
                             if (gen != generation || !running) return;
                             if (ec) return retry("resolve " + config.host + ": " + ec.message());
                             asio::async_connect(socket, results,
                                                 [this, gen](boost::system::error_code cec, const tcp::endpoint&) {
                                                   if (gen != generation || !running) return;
                                                   if (cec) return retry("connect: " + cec.message());
                                                   on_connected();
                                                 });
                           });
  }

  void retry(const std::string& why) {
    set_error(why);
    boost::system::error_code ec;
    socket.close(ec);
    retry_timer.expires_after(config.retry_interval);
    retry_timer.async_wait([this](boost::system::error_code tec) {
      if (!tec && running) connect();
    });
  }

  void on_connected() {
    open = true;
    boost::system::error_code ec;
    socket.set_option(tcp::no_delay(true), ec);
    decoder = FrameDecoder(config.max_payload_bytes);
    outbound.clear();
    writing = false;
    last_rx = SteadyTime::now();
    handshake_deadline = last_rx + config.handshake_timeout;
    client_nonce = security::random_nonce();
    challenged = false;
    proto::VeHello hello;
    hello.set_client_nonce(client_nonce.data(), client_nonce.size());
    hello.set_protocol_version(kProtocolVersion);
    hello.set_station_name(config.station_name);
    hello.set_role(to_proto(config.role));
    enqueue(FrameType::hello, hello);
    do_read(generation);
  }

  void drop(const std::string& why, bool count_disconnect = true) {
    if (!open) return;
    open = false;
    set_error(why);
    ++generation;  // invalidates in-flight handlers of this connection
    boost::system::error_code ec;
    socket.shutdown(tcp::socket::shutdown_both, ec);
    socket.close(ec);
    outbound.clear();
    writing = false;
    const bool was_up = up.exchange(false);
    if (was_up && count_disconnect) disconnects.fetch_add(1, std::memory_order_relaxed);
    fail_pending("connection to the HRTC lost");
    if (was_up && on_connection) on_connection(false, proto::VeHelloAck{}, why);
    if (running) {
      retry_timer.expires_after(config.retry_interval);
      retry_timer.async_wait([this](boost::system::error_code tec) {
        if (!tec && running) connect();
      });
    }
  }

  void fail_pending(const std::string& why) {
    auto p = std::move(pending);
    pending.clear();
    for (auto& [id, entry] : p) {
      proto::VeCommandReply r;
      r.set_command_id(id);
      r.set_result(proto::VE_RESULT_TIMEOUT);
      r.set_message(why);
      if (entry.handler) entry.handler(r);
    }
  }

  void do_read(std::uint64_t gen) {
    socket.async_read_some(asio::buffer(read_buf), [this, gen](boost::system::error_code ec, std::size_t n) {
      if (gen != generation || !running) return;
      if (ec) {
        if (ec == asio::error::eof && !decoder.finish()) {
          drop(decoder.error());
          protocol_errors.fetch_add(1, std::memory_order_release);
          return;
        }
        return drop(ec == asio::error::eof ? "the HRTC closed the connection" : "read: " + ec.message());
      }
      last_rx = SteadyTime::now();
      decoder.feed(std::span<const std::uint8_t>(read_buf.data(), n));
      Frame f;
      for (;;) {
        const auto r = decoder.next(f);
        if (r == FrameDecoder::Result::need_more) break;
        if (r == FrameDecoder::Result::error) {
          drop(decoder.error());
          protocol_errors.fetch_add(1, std::memory_order_release);
          return;
        }
        if (!on_frame(f) || gen != generation) return;
      }
      do_read(gen);
    });
  }

  bool on_frame(const Frame& f) {
    std::string reason;
    if (!up && !challenged && f.type == FrameType::challenge) {
      proto::VeChallenge ch;
      if (!parse_frame(f, ch, reason) || ch.server_nonce().size() != server_nonce.size()) {
        drop(reason.empty() ? "challenge: server_nonce is not " + std::to_string(server_nonce.size()) + " bytes" : reason);
        protocol_errors.fetch_add(1, std::memory_order_release);
        return false;
      }
      std::copy(ch.server_nonce().begin(), ch.server_nonce().end(), server_nonce.begin());
      challenged = true;
      hrtc_role = static_cast<std::uint8_t>(ch.hrtc_role());
      const security::Proof p = security::challenge_proof(*config.secret, security::ProofSide::client, role_byte(),
                                                          client_nonce, server_nonce);
      proto::VeAuth auth;
      auth.set_client_proof(p.data(), p.size());
      enqueue(FrameType::auth, auth);
      return true;
    }
    if (!up) {
      if (f.type != FrameType::hello_ack) {
        drop("expected hello_ack first, got " + std::string(to_string(f.type)));
        protocol_errors.fetch_add(1, std::memory_order_release);
        return false;
      }
      proto::VeHelloAck ack;
      if (!parse_frame(f, ack, reason)) {
        drop(reason);
        protocol_errors.fetch_add(1, std::memory_order_release);
        return false;
      }
      if (!ack.accepted()) {
        // The reason first, then the count (release): whoever sees the count sees why.
        drop("the HRTC refused the handshake: " + ack.reason());
        if (challenged) auth_failed.fetch_add(1, std::memory_order_release);
        return false;
      }
      const auto& sp = ack.server_proof();
      if (!challenged ||
          !security::verify_challenge_proof(*config.secret, security::ProofSide::server, role_byte(), client_nonce,
                                            server_nonce,
                                            std::span(reinterpret_cast<const std::uint8_t*>(sp.data()), sp.size()))) {
        drop("the peer at " + config.host + ":" + std::to_string(config.port) +
             " did not prove it holds the site key: not our HRTC (or another key)");
        auth_failed.fetch_add(1, std::memory_order_release);
        return false;
      }
      // A slow status rate must not look like a dead HRTC: allow three status periods.
      effective_silence = config.silence_timeout;
      if (ack.status_rate_hz() > 0)
        effective_silence = std::max(effective_silence, std::chrono::milliseconds(static_cast<std::int64_t>(
                                                            3000.0 / ack.status_rate_hz())));
      up = true;
      connections.fetch_add(1, std::memory_order_relaxed);
      set_error("");
      if (on_connection) on_connection(true, ack, "");
      return true;
    }
    if (f.type == FrameType::status) {
      proto::VeStatus st;
      if (!parse_frame(f, st, reason)) {
        drop(reason);
        protocol_errors.fetch_add(1, std::memory_order_release);
        return false;
      }
      status_received.fetch_add(1, std::memory_order_relaxed);
      if (on_status) on_status(st);
      return true;
    }
    if (f.type == FrameType::command_reply) {
      proto::VeCommandReply r;
      if (!parse_frame(f, r, reason)) {
        drop(reason);
        protocol_errors.fetch_add(1, std::memory_order_release);
        return false;
      }
      replies_received.fetch_add(1, std::memory_order_relaxed);
      auto it = pending.find(r.command_id());
      if (it != pending.end()) {
        auto handler = std::move(it->second.handler);
        pending.erase(it);
        if (handler) handler(r);
      }
      return true;
    }
    drop("unexpected " + std::string(to_string(f.type)) + " frame from the HRTC");
    protocol_errors.fetch_add(1, std::memory_order_release);
    return false;
  }

  // The proofs cover the HRTC's role as its challenge names it.
  std::uint8_t role_byte() const noexcept { return hrtc_role; }

  void enqueue(FrameType type, const google::protobuf::MessageLite& m) {
    std::vector<std::uint8_t> bytes;
    if (!append_frame(type, m, bytes, config.max_payload_bytes)) {
      set_error("could not encode a " + std::string(to_string(type)) + " frame");
      return;
    }
    outbound.push_back(std::move(bytes));
    if (!writing) do_write(generation);
  }

  void do_write(std::uint64_t gen) {
    if (outbound.empty()) {
      writing = false;
      return;
    }
    writing = true;
    asio::async_write(socket, asio::buffer(outbound.front()), [this, gen](boost::system::error_code ec, std::size_t) {
      if (gen != generation) return;
      if (ec) return drop("write: " + ec.message());
      outbound.pop_front();
      do_write(gen);
    });
  }

  void arm_watchdog() {
    watchdog.expires_after(std::chrono::milliseconds(50));
    watchdog.async_wait([this](boost::system::error_code ec) {
      if (ec || !running) return;
      const auto now = SteadyTime::now();
      if (open && !up && now > handshake_deadline) drop("no hello_ack within " + std::to_string(config.handshake_timeout.count()) + " ms");
      else if (open && up && now - last_rx > effective_silence)
        drop("no frame from the HRTC for " + std::to_string(effective_silence.count()) + " ms");
      for (auto it = pending.begin(); it != pending.end();) {
        if (it->second.deadline <= now) {
          proto::VeCommandReply r;
          r.set_command_id(it->first);
          r.set_result(proto::VE_RESULT_TIMEOUT);
          r.set_message("no reply from the HRTC within " + std::to_string(config.command_timeout.count()) + " ms");
          auto handler = std::move(it->second.handler);
          it = pending.erase(it);
          if (handler) handler(r);
        } else {
          ++it;
        }
      }
      arm_watchdog();
    });
  }
};

VeLinkClient::VeLinkClient(VeLinkClientConfig config, StatusHandler on_status, ConnectionHandler on_connection) {
  config.validate();
  impl_ = std::make_unique<Impl>(std::move(config), std::move(on_status), std::move(on_connection));
}

VeLinkClient::~VeLinkClient() { stop(); }

void VeLinkClient::start() {
  if (impl_->running.exchange(true)) throw StateError("VeLinkClient::start called twice");
  asio::post(impl_->io, [this] {
    impl_->connect();
    impl_->arm_watchdog();
  });
  impl_->thread = std::thread([this] { impl_->io.run(); });
}

void VeLinkClient::stop() noexcept {
  if (!impl_ || !impl_->running.exchange(false)) return;
  asio::post(impl_->io, [this] {
    boost::system::error_code ec;
    impl_->retry_timer.cancel();
    impl_->watchdog.cancel();
    impl_->resolver.cancel();
    impl_->socket.close(ec);
    impl_->io.stop();
  });
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint32_t VeLinkClient::send(proto::VeCommand command, ReplyHandler on_reply) {
  const std::uint32_t id = impl_->next_id.fetch_add(1, std::memory_order_relaxed);
  command.set_command_id(id);
  asio::post(impl_->io, [this, id, command = std::move(command), on_reply = std::move(on_reply)]() mutable {
    auto& m = *impl_;
    if (!m.up) {
      proto::VeCommandReply r;
      r.set_command_id(id);
      r.set_result(proto::VE_RESULT_TIMEOUT);
      r.set_message("not connected to the HRTC");
      if (on_reply) on_reply(r);
      return;
    }
    m.pending[id] = Impl::Pending{std::move(on_reply), SteadyTime::now() + m.config.command_timeout};
    m.commands_sent.fetch_add(1, std::memory_order_relaxed);
    m.enqueue(FrameType::command, command);
  });
  return id;
}

bool VeLinkClient::connected() const noexcept { return impl_->up.load(); }

VeLinkClientStats VeLinkClient::stats() const noexcept {
  const auto& m = *impl_;
  // acquire: a counter is raised after the error that explains it (last_error()).
  auto g = [](const std::atomic<std::uint64_t>& a) { return a.load(std::memory_order_acquire); };
  return {g(m.connect_attempts), g(m.connections),    g(m.disconnects),      g(m.status_received),
          g(m.protocol_errors),  g(m.auth_failed),     g(m.commands_sent),  g(m.replies_received)};
}

std::string VeLinkClient::last_error() const {
  std::lock_guard lock(impl_->error_mutex);
  return impl_->last_error;
}

}  // namespace telementor::ve_link
