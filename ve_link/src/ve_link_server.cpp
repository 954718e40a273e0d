#include "telementor/error.hpp"
#include <telementor/ve_link/proto_convert.hpp>
#include <telementor/ve_link/ve_link_server.hpp>
#include "telementor/core/allow_list.hpp"
#include "telementor/security/challenge.hpp"

#include <utility>  // before Asio: GCC 12 + Boost 1.74 need std::exchange declared first
#include <boost/asio.hpp>
#include <boost/lockfree/spsc_queue.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace telementor::ve_link {

namespace asio = boost::asio;
using asio::ip::tcp;
using Clock = std::chrono::steady_clock;

void VeLinkServerConfig::validate() const {
  auto fail = [](const std::string& what) { throw InvalidArgument("VeLinkServerConfig: " + what); };
  boost::system::error_code ec;
  asio::ip::make_address(bind_address, ec);
  if (ec) fail("bind_address '" + bind_address + "' is not an IP address literal");
  try {
    (void)core::AddressAllowList::from_strings(allowed_peers, "allowed_peers");
  } catch (const InvalidArgument& e) {
    fail(e.what());
  }
  if (!(status_rate_hz > 0.0 && status_rate_hz <= 10000.0))
    fail("status_rate_hz must be in (0, 10000], got " + std::to_string(status_rate_hz));
  if (outbound_queue_frames < 2) fail("outbound_queue_frames must be >= 2");
  if (status_queue_capacity < 2) fail("status_queue_capacity must be >= 2");
  if (command_queue_capacity < 1) fail("command_queue_capacity must be >= 1");
  if (max_payload_bytes < 1024) fail("max_payload_bytes must be >= 1024");
  if (!secret)
    fail("secret is not set: a VE station must prove it holds the site's key or VE token (docs/security.md)");
  if (handshake_timeout.count() <= 0) fail("handshake_timeout must be > 0 ms");
  if (max_pending_connections < 1) fail("max_pending_connections must be >= 1");
  if (outbound_stall_timeout.count() <= 0) fail("outbound_stall_timeout must be > 0 ms");
  if (command_timeout.count() <= 0) fail("command_timeout must be > 0 ms");
  if (socket_send_buffer_bytes < 0) fail("socket_send_buffer_bytes must be >= 0");
  const auto& l = limits;
  if (!(std::isfinite(l.kp_min_n_mm) && std::isfinite(l.kp_max_n_mm) && l.kp_min_n_mm >= 0 &&
        l.kp_min_n_mm <= l.kp_max_n_mm))
    fail("limits.kp must satisfy 0 <= kp_min_n_mm <= kp_max_n_mm");
  if (!(std::isfinite(l.kd_min_n_s_mm) && std::isfinite(l.kd_max_n_s_mm) && l.kd_min_n_s_mm >= 0 &&
        l.kd_min_n_s_mm <= l.kd_max_n_s_mm))
    fail("limits.kd must satisfy 0 <= kd_min_n_s_mm <= kd_max_n_s_mm");
}

namespace {

struct Reply {
  std::uint32_t id = 0;
  CommandResult result = CommandResult::ok;
};

struct Counters {
  std::atomic<std::uint64_t> connections_accepted{0}, connections_refused{0}, connections_replaced{0},
      handshakes_failed{0}, auth_failed{0}, pending_evicted{0}, slow_clients_closed{0}, protocol_errors{0}, status_published{0}, status_feed_overflow{0}, status_sent{0},
      status_dropped{0}, commands_received{0}, commands_rejected{0}, commands_forwarded{0}, commands_timed_out{0},
      replies_sent{0};
  std::atomic<bool> client_connected{false};
};

// release (and acquire in stats()): a count is visible no later than what it led to.
void bump(std::atomic<std::uint64_t>& c) noexcept { c.fetch_add(1, std::memory_order_release); }

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

struct VeLinkServer::Impl {
  struct Outgoing {
    FrameType type;
    std::vector<std::uint8_t> bytes;
  };

  // One VE station connection. Lives on the I/O thread only.
  struct Session : std::enable_shared_from_this<Session> {
    Session(Impl& owner, tcp::socket s)
        : impl(owner), socket(std::move(s)), decoder(owner.config.max_payload_bytes), handshake_timer(socket.get_executor()) {}

    Impl& impl;
    tcp::socket socket;
    FrameDecoder decoder;
    asio::steady_timer handshake_timer;
    std::array<std::uint8_t, 8192> read_buf{};
    std::deque<Outgoing> outbound;
    std::size_t drops_in_a_row = 0;  // frames dropped since the last one the socket took
    Clock::time_point last_progress = Clock::now();  // the socket last took a frame (or the queue was empty)
    bool writing = false;
    bool challenged = false;  // hello seen, challenge sent: the next frame is the proof
    bool handshaken = false;  // authenticated
    core::Role claimed = core::Role::unspecified;
    security::Nonce client_nonce{};
    security::Nonce server_nonce{};
    bool closing = false;   // close after the queue drains (refused handshake)
    bool closed = false;
    std::string peer;
  };

  explicit Impl(VeLinkServerConfig c)
      : config(std::move(c)),
        acceptor(io),
        status_q(config.status_queue_capacity),
        command_q(config.command_queue_capacity),
        reply_q(config.command_queue_capacity * 2),
        tick_timer(io) {
    allowed = core::AddressAllowList::from_strings(config.allowed_peers, "allowed_peers");
    const tcp::endpoint ep(asio::ip::make_address(config.bind_address), config.port);
    try {
      acceptor.open(ep.protocol());
      acceptor.set_option(tcp::acceptor::reuse_address(true));
      acceptor.bind(ep);
      acceptor.listen();
    } catch (const boost::system::system_error& e) {
      throw IoError("VeLinkServer: cannot listen on " + config.bind_address + ":" +
                               std::to_string(config.port) + ": " + e.code().message());
    }
    bound_port = acceptor.local_endpoint().port();
    const double period_s = 1.0 / config.status_rate_hz;
    status_period = std::chrono::nanoseconds(static_cast<std::int64_t>(period_s * 1e9));
    // Wake at twice the status rate (but at least every 5 ms) so replies and
    // timeouts are handled promptly and decimation sees every snapshot.
    decimation_slack_ns = std::min<std::int64_t>(status_period.count() / 4, 500'000);
    tick_period = std::min<std::chrono::nanoseconds>(status_period / 2, std::chrono::milliseconds(5));
  }

  VeLinkServerConfig config;
  asio::io_context io;
  tcp::acceptor acceptor;
  core::AddressAllowList allowed;  // loopback unless config.allowed_peers says otherwise
  std::uint16_t bound_port = 0;
  boost::lockfree::spsc_queue<StatusSnapshot> status_q;
  boost::lockfree::spsc_queue<Command> command_q;
  boost::lockfree::spsc_queue<Reply> reply_q;
  asio::steady_timer tick_timer;
  std::chrono::nanoseconds status_period{};
  std::chrono::nanoseconds tick_period{};
  std::thread thread;
  std::atomic<bool> running{false};
  Counters counters;
  mutable std::mutex error_mutex;
  std::string last_error;

  // I/O-thread state.
  std::shared_ptr<Session> session;                 // the authenticated VE station, if any
  std::deque<std::shared_ptr<Session>> unproven;    // connections still in the handshake
  std::map<std::uint32_t, Clock::time_point> pending;  // forwarded command id → deadline
  bool have_next_due = false;
  std::int64_t next_due_ns = 0;
  std::int64_t decimation_slack_ns = 0;
  proto::VeStatus status_msg;  // reused to keep allocations down

  void set_error(std::string e) {
    std::lock_guard lock(error_mutex);
    last_error = std::move(e);
  }

  bool peer_allowed(const asio::ip::address& a) const noexcept {
    // allows() judges an IPv4 peer on a dual-stack socket (::ffff:a.b.c.d) as IPv4.
    return allowed.allows(a.is_v4() ? core::IpAddress::v4(a.to_v4().to_uint()) : core::IpAddress::v6(a.to_v6().to_bytes()));
  }

  void do_accept() {
    acceptor.async_accept([this](boost::system::error_code ec, tcp::socket socket) {
      if (ec) {
        if (ec == asio::error::operation_aborted) return;
        set_error("accept: " + ec.message());
        do_accept();
        return;
      }
      boost::system::error_code ep_ec;
      const auto remote = socket.remote_endpoint(ep_ec);
      if (ep_ec || !peer_allowed(remote.address())) {
        bump(counters.connections_refused);
        set_error("refused VE connection from " + (ep_ec ? std::string("unknown peer") : remote.address().to_string()) +
                  ": address not allowed");
        socket.close(ep_ec);
        do_accept();
        return;
      }
      bump(counters.connections_accepted);
      // A connection that has not proved the key never touches the authenticated one; the
      // oldest pending one makes room when there are too many.
      if (unproven.size() >= config.max_pending_connections) {
        bump(counters.pending_evicted);
        bump(counters.handshakes_failed);
        close_session(unproven.front(), "closed unauthenticated for a newer connection");
      }
      boost::system::error_code opt_ec;
      socket.set_option(tcp::no_delay(true), opt_ec);
      if (config.socket_send_buffer_bytes > 0)
        socket.set_option(asio::socket_base::send_buffer_size(config.socket_send_buffer_bytes), opt_ec);
      auto s = std::make_shared<Session>(*this, std::move(socket));
      s->peer = remote.address().to_string() + ":" + std::to_string(remote.port());
      unproven.push_back(s);
      start_handshake_timer(s);
      do_read(s);
      do_accept();
    });
  }

  void start_handshake_timer(const std::shared_ptr<Session>& s) {
    s->handshake_timer.expires_after(config.handshake_timeout);
    s->handshake_timer.async_wait([this, s](boost::system::error_code ec) {
      if (ec || s->closed || s->handshaken) return;
      bump(counters.handshakes_failed);
      close_session(s, "no proof of the key within " + std::to_string(config.handshake_timeout.count()) + " ms");
    });
  }

  // By value: callers pass elements of unproven, which this erases.
  void close_session(std::shared_ptr<Session> s, const std::string& why) {
    if (s->closed) return;
    s->closed = true;
    if (!why.empty()) set_error("VE station " + s->peer + ": " + why);
    boost::system::error_code ec;
    s->handshake_timer.cancel();
    s->socket.shutdown(tcp::socket::shutdown_both, ec);
    s->socket.close(ec);
    std::erase(unproven, s);
    if (session == s) {
      session.reset();
      counters.client_connected.store(false, std::memory_order_release);
      pending.clear();
    }
  }

  void do_read(const std::shared_ptr<Session>& s) {
    s->socket.async_read_some(asio::buffer(s->read_buf), [this, s](boost::system::error_code ec, std::size_t n) {
      if (s->closed) return;
      if (ec) {
        if (ec == asio::error::eof) {
          if (!s->decoder.finish()) {
            bump(counters.protocol_errors);
            close_session(s, s->decoder.error());
          } else {
            close_session(s, "VE station disconnected");
          }
        } else {
          close_session(s, "read: " + ec.message());
        }
        return;
      }
      s->decoder.feed(std::span<const std::uint8_t>(s->read_buf.data(), n));
      Frame f;
      for (;;) {
        const auto r = s->decoder.next(f);
        if (r == FrameDecoder::Result::need_more) break;
        if (r == FrameDecoder::Result::error) {
          bump(s->handshaken ? counters.protocol_errors : counters.handshakes_failed);
          close_session(s, s->decoder.error());
          return;
        }
        if (!on_frame(s, f)) return;
      }
      do_read(s);
    });
  }

  // Returns false when the session was closed.
  bool on_frame(const std::shared_ptr<Session>& s, const Frame& f) {
    std::string reason;
    if (s->closing) return false;  // refused: nothing more is read, the refusal is being written
    if (!s->handshaken) return s->challenged ? on_auth(s, f) : on_hello(s, f);
    if (f.type != FrameType::command) {
      bump(counters.protocol_errors);
      close_session(s, "unexpected " + std::string(to_string(f.type)) + " frame from the VE station");
      return false;
    }
    proto::VeCommand cmd;
    if (!parse_frame(f, cmd, reason)) {
      bump(counters.protocol_errors);
      close_session(s, reason);
      return false;
    }
    bump(counters.commands_received);
    on_command(s, cmd);
    return true;
  }

  // The limits and role every VeHelloAck carries.
  proto::VeHelloAck make_ack() const {
    proto::VeHelloAck ack;
    ack.set_protocol_version(kProtocolVersion);
    ack.set_hrtc_role(to_proto(config.role));
    ack.set_status_rate_hz(config.status_rate_hz);
    ack.set_kp_min_n_mm(config.limits.kp_min_n_mm);
    ack.set_kp_max_n_mm(config.limits.kp_max_n_mm);
    ack.set_kd_min_n_s_mm(config.limits.kd_min_n_s_mm);
    ack.set_kd_max_n_s_mm(config.limits.kd_max_n_s_mm);
    return ack;
  }

  void refuse(const std::shared_ptr<Session>& s, proto::VeHelloAck ack, const std::string& why) {
    ack.set_accepted(false);
    ack.set_reason(why);
    // Counted and said before the refusal goes out: a station that has read it may look.
    bump(counters.handshakes_failed);
    set_error("VE station " + s->peer + ": handshake refused: " + why);
    enqueue(s, FrameType::hello_ack, ack);
    s->closing = true;  // closed once the refusal is written
  }

  bool fail_handshake(const std::shared_ptr<Session>& s, const std::string& why) {
    bump(counters.handshakes_failed);
    close_session(s, why);
    return false;
  }

  // The role byte both proofs cover: the HRTC's own, so a proof for the trainee's HRTC is
  // no proof for the mentor's even under one key.
  std::uint8_t proof_role() const noexcept { return static_cast<std::uint8_t>(to_proto(config.role)); }

  static bool copy_nonce(const std::string& bytes, security::Nonce& out) {
    if (bytes.size() != out.size()) return false;
    std::copy(bytes.begin(), bytes.end(), out.begin());
    return true;
  }

  bool on_hello(const std::shared_ptr<Session>& s, const Frame& f) {
    std::string reason;
    if (f.type != FrameType::hello)
      return fail_handshake(s, "expected a hello frame first, got " + std::string(to_string(f.type)));
    proto::VeHello hello;
    if (!parse_frame(f, hello, reason)) return fail_handshake(s, reason);
    const core::Role claimed = from_proto(hello.role());
    if (hello.protocol_version() != kProtocolVersion) {
      refuse(s, make_ack(),
             "protocol version " + std::to_string(hello.protocol_version()) + " not supported (this HRTC speaks " +
                 std::to_string(kProtocolVersion) + ", which proves the site key; update the VE station)");
      return true;
    }
    if (claimed != core::Role::unspecified && config.role != core::Role::unspecified && claimed != config.role) {
      refuse(s, make_ack(),
             "VE station is configured as " + std::string(to_string(claimed)) + " but this HRTC is the " +
                 std::string(to_string(config.role)));
      return true;
    }
    if (!copy_nonce(hello.client_nonce(), s->client_nonce))
      return fail_handshake(s, "hello: client_nonce of " + std::to_string(hello.client_nonce().size()) +
                                   " bytes (expected " + std::to_string(security::kNonceBytes) + ")");
    s->claimed = claimed;
    s->server_nonce = security::random_nonce();
    proto::VeChallenge ch;
    ch.set_protocol_version(kProtocolVersion);
    ch.set_server_nonce(s->server_nonce.data(), s->server_nonce.size());
    ch.set_hrtc_role(to_proto(config.role));
    s->challenged = true;
    enqueue(s, FrameType::challenge, ch);
    return !s->closed;
  }

  bool on_auth(const std::shared_ptr<Session>& s, const Frame& f) {
    std::string reason;
    if (f.type != FrameType::auth)
      return fail_handshake(s, "expected an auth frame after the challenge, got " + std::string(to_string(f.type)));
    proto::VeAuth auth;
    if (!parse_frame(f, auth, reason)) return fail_handshake(s, reason);
    const auto& p = auth.client_proof();
    if (!security::verify_challenge_proof(*config.secret, security::ProofSide::client, proof_role(), s->client_nonce,
                                          s->server_nonce,
                                          std::span(reinterpret_cast<const std::uint8_t*>(p.data()), p.size()))) {
      bump(counters.auth_failed);
      refuse(s, make_ack(), "the VE station's proof of the key does not verify (wrong key or VE token file)");
      return true;
    }
    proto::VeHelloAck ack = make_ack();
    ack.set_accepted(true);
    const security::Proof mine = security::challenge_proof(*config.secret, security::ProofSide::server, proof_role(),
                                                           s->client_nonce, s->server_nonce);
    ack.set_server_proof(mine.data(), mine.size());
    std::erase(unproven, s);
    if (session) {
      bump(counters.connections_replaced);
      close_session(session, "replaced by a newly authenticated VE station");
    }
    session = s;
    pending.clear();
    s->handshaken = true;
    s->handshake_timer.cancel();
    counters.client_connected.store(true, std::memory_order_release);
    enqueue(s, FrameType::hello_ack, ack);
    return !s->closed;
  }

  void answer(const std::shared_ptr<Session>& s, std::uint32_t id, CommandResult r, const std::string& message) {
    proto::VeCommandReply reply;
    reply.set_command_id(id);
    reply.set_result(to_proto(r));
    reply.set_message(message);
    enqueue(s, FrameType::command_reply, reply);
    bump(counters.replies_sent);
  }

  void reject(const std::shared_ptr<Session>& s, std::uint32_t id, CommandResult r, const std::string& message) {
    bump(counters.commands_rejected);
    answer(s, id, r, message);
  }

  void on_command(const std::shared_ptr<Session>& s, const proto::VeCommand& in) {
    Command c;
    c.id = in.command_id();
    if (pending.count(c.id) != 0) return reject(s, c.id, CommandResult::invalid, "command id " + std::to_string(c.id) + " is already in flight");
    switch (in.kind_case()) {
      case proto::VeCommand::kStartMentoring: c.kind = CommandKind::start_mentoring; break;
      case proto::VeCommand::kStopMentoring: c.kind = CommandKind::stop_mentoring; break;
      case proto::VeCommand::kSetPredictor: {
        const auto p = from_proto(in.set_predictor().predictor());
        if (!p)
          return reject(s, c.id, CommandResult::invalid,
                        "set_predictor: unknown predictor " + std::to_string(in.set_predictor().predictor()));
        c.kind = CommandKind::set_predictor;
        c.predictor = *p;
        break;
      }
      case proto::VeCommand::kSetGains: {
        const auto& g = in.set_gains();
        const auto& l = config.limits;
        if (!(g.kp_n_mm() >= l.kp_min_n_mm && g.kp_n_mm() <= l.kp_max_n_mm))
          return reject(s, c.id, CommandResult::out_of_limits,
                        "set_gains: kp " + fmt(g.kp_n_mm()) + " N/mm outside [" + fmt(l.kp_min_n_mm) + ", " +
                            fmt(l.kp_max_n_mm) + "]");
        if (!(g.kd_n_s_mm() >= l.kd_min_n_s_mm && g.kd_n_s_mm() <= l.kd_max_n_s_mm))
          return reject(s, c.id, CommandResult::out_of_limits,
                        "set_gains: kd " + fmt(g.kd_n_s_mm()) + " N*s/mm outside [" + fmt(l.kd_min_n_s_mm) + ", " +
                            fmt(l.kd_max_n_s_mm) + "]");
        c.kind = CommandKind::set_gains;
        c.kp_n_mm = g.kp_n_mm();
        c.kd_n_s_mm = g.kd_n_s_mm();
        break;
      }
      case proto::VeCommand::KIND_NOT_SET:
        return reject(s, c.id, CommandResult::invalid, "command " + std::to_string(c.id) + " names no action");
    }
    if (pending.size() >= config.command_queue_capacity || !command_q.push(c))
      return reject(s, c.id, CommandResult::busy, "too many commands in flight");
    pending.emplace(c.id, Clock::now() + config.command_timeout);
    bump(counters.commands_forwarded);
  }

  void enqueue(const std::shared_ptr<Session>& s, FrameType type, const google::protobuf::MessageLite& m) {
    if (s->closed) return;
    if (s->outbound.size() >= config.outbound_queue_frames) {
      // Drop the oldest status frame that is not being written (the front is in flight).
      bool dropped = false, drop_this = false;
      for (auto it = s->outbound.begin() + (s->writing ? 1 : 0); it != s->outbound.end(); ++it) {
        if (it->type == FrameType::status) {
          s->outbound.erase(it);
          dropped = true;
          break;
        }
      }
      if (!dropped && type == FrameType::status) dropped = drop_this = true;  // this one, then
      if (dropped) {
        bump(counters.status_dropped);
        ++s->drops_in_a_row;
      }
      // A station that does not read: its queue is all replies, or it has let frames drop
      // for a long stretch. Close it; its queue (and the memory) goes with it.
      if (!dropped || Clock::now() - s->last_progress >= config.outbound_stall_timeout) {
        // Closed first, then counted: whoever sees the count sees the station gone.
        close_session(s, "not reading: " + std::to_string(s->drops_in_a_row) + " frames dropped in a row, " +
                             std::to_string(s->outbound.size()) + " waiting");
        bump(counters.slow_clients_closed);
        return;
      }
      if (drop_this) return;
    }
    Outgoing o{type, {}};
    if (!append_frame(type, m, o.bytes, config.max_payload_bytes)) {
      set_error("could not encode a " + std::string(to_string(type)) + " frame");
      return;
    }
    if (s->outbound.empty()) s->last_progress = Clock::now();  // idle until now: nothing was owed
    s->outbound.push_back(std::move(o));
    if (!s->writing) do_write(s);
  }

  void do_write(const std::shared_ptr<Session>& s) {
    if (s->outbound.empty() || s->closed) {
      s->writing = false;
      if (s->closing && !s->closed) close_session(s, "");
      return;
    }
    s->writing = true;
    asio::async_write(s->socket, asio::buffer(s->outbound.front().bytes),
                      [this, s](boost::system::error_code ec, std::size_t) {
                        if (s->closed) return;
                        if (ec) {
                          close_session(s, "write: " + ec.message());
                          return;
                        }
                        if (s->outbound.front().type == FrameType::status) bump(counters.status_sent);
                        s->outbound.pop_front();
                        s->drops_in_a_row = 0;
                        s->last_progress = Clock::now();
                        do_write(s);
                      });
  }

  void on_tick() {
    // Status: drain everything the producer queued; forward at most one per status period
    // of the snapshots' own time line, so the feed rate and this timer never alias.
    StatusSnapshot snap;
    while (status_q.pop(snap)) {
      const std::int64_t t = snap.hrtc_time_ns;
      const std::int64_t period = status_period.count();
      const bool due = !have_next_due || t >= next_due_ns - decimation_slack_ns || t < next_due_ns - 2 * period;
      if (!due) continue;
      // Advance on the nominal grid so a feed at exactly the status rate, with some
      // jitter in its stamps, is passed through one for one; resync after a gap.
      next_due_ns = have_next_due ? next_due_ns + period : t + period;
      if (next_due_ns <= t) next_due_ns = t + period;
      have_next_due = true;
      if (session && session->handshaken) send_status(snap);
    }
    // Replies from the HRTC.
    Reply r;
    while (reply_q.pop(r)) {
      auto it = pending.find(r.id);
      if (it == pending.end() || !session) continue;  // timed out already, or client gone
      pending.erase(it);
      answer(session, r.id, r.result, r.result == CommandResult::ok ? "" : std::string(to_string(r.result)));
    }
    const auto now = Clock::now();
    for (auto it = pending.begin(); it != pending.end();) {
      if (it->second <= now) {
        bump(counters.commands_timed_out);
        if (session)
          answer(session, it->first, CommandResult::timeout,
                 "the HRTC did not answer within " + std::to_string(config.command_timeout.count()) + " ms");
        it = pending.erase(it);
      } else {
        ++it;
      }
    }
    tick_timer.expires_after(tick_period);
    tick_timer.async_wait([this](boost::system::error_code ec) {
      if (!ec) on_tick();
    });
  }

  void send_status(const StatusSnapshot& s) {
    status_msg.Clear();
    to_proto(s, status_msg);
    status_msg.set_status_dropped(counters.status_dropped.load(std::memory_order_relaxed));
    enqueue(session, FrameType::status, status_msg);
  }
};

VeLinkServer::VeLinkServer(VeLinkServerConfig config) {
  config.validate();  // before any queue is sized from it
  impl_ = std::make_unique<Impl>(std::move(config));
}

VeLinkServer::~VeLinkServer() { stop(); }

void VeLinkServer::start() {
  if (impl_->running.exchange(true)) throw StateError("VeLinkServer::start called twice");
  impl_->do_accept();
  impl_->on_tick();
  impl_->thread = std::thread([this] { impl_->io.run(); });
}

void VeLinkServer::stop() noexcept {
  if (!impl_ || !impl_->running.exchange(false)) return;
  asio::post(impl_->io, [this] {
    boost::system::error_code ec;
    impl_->acceptor.close(ec);
    impl_->tick_timer.cancel();
    if (impl_->session) impl_->close_session(impl_->session, "");
    while (!impl_->unproven.empty()) impl_->close_session(impl_->unproven.front(), "");
    impl_->io.stop();
  });
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint16_t VeLinkServer::port() const noexcept { return impl_->bound_port; }

bool VeLinkServer::publish_status(const StatusSnapshot& snapshot) noexcept {
  if (impl_->status_q.push(snapshot)) {
    bump(impl_->counters.status_published);
    return true;
  }
  bump(impl_->counters.status_feed_overflow);
  return false;
}

bool VeLinkServer::poll_command(Command& out) noexcept { return impl_->command_q.pop(out); }

bool VeLinkServer::reply(std::uint32_t id, CommandResult result) noexcept { return impl_->reply_q.push(Reply{id, result}); }

VeLinkServerStats VeLinkServer::stats() const noexcept {
  const auto& c = impl_->counters;
  auto g = [](const std::atomic<std::uint64_t>& a) { return a.load(std::memory_order_acquire); };
  VeLinkServerStats s;
  s.connections_accepted = g(c.connections_accepted);
  s.connections_refused = g(c.connections_refused);
  s.connections_replaced = g(c.connections_replaced);
  s.handshakes_failed = g(c.handshakes_failed);
  s.auth_failed = g(c.auth_failed);
  s.pending_evicted = g(c.pending_evicted);
  s.slow_clients_closed = g(c.slow_clients_closed);
  s.protocol_errors = g(c.protocol_errors);
  s.status_published = g(c.status_published);
  s.status_feed_overflow = g(c.status_feed_overflow);
  s.status_sent = g(c.status_sent);
  s.status_dropped = g(c.status_dropped);
  s.commands_received = g(c.commands_received);
  s.commands_rejected = g(c.commands_rejected);
  s.commands_forwarded = g(c.commands_forwarded);
  s.commands_timed_out = g(c.commands_timed_out);
  s.replies_sent = g(c.replies_sent);
  s.client_connected = c.client_connected.load(std::memory_order_acquire);
  return s;
}

std::string VeLinkServer::last_error() const {
  std::lock_guard lock(impl_->error_mutex);
  return impl_->last_error;
}

const VeLinkServerConfig& VeLinkServer::config() const noexcept { return impl_->config; }

}  // namespace telementor::ve_link
