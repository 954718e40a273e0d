#include <telementor/ve_station/web_server.hpp>

#include "telementor/error.hpp"

#include <utility>  // before Boost 1.74's asio/awaitable.hpp, which uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

namespace telementor::ve_station {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

void WebServerConfig::validate() const {
  auto fail = [](const std::string& what) { throw InvalidArgument("ve_station --web: " + what); };
  const auto a = core::IpAddress::parse(address);
  if (!a) fail("'" + address + "' is not an IPv4 or IPv6 literal");
  if (!core::AddressAllowList{}.allows(*a) && allowed_peers.networks().empty())
    fail("listening on " + address + " (not loopback) needs an allow-list of peers (--web-allow NET, as the VE "
         "channel's allowed_peers); see docs/security.md");
  if (root.empty()) fail("no directory with the page's files (--web-root)");
  if (!(frame_rate_hz >= 30.0 && frame_rate_hz <= 500.0))
    fail("frame rate must be in [30, 500] Hz, got " + std::to_string(frame_rate_hz));
  if (max_queued_frames < 1 || max_queued_frames > 1024) fail("max_queued_frames must be in [1, 1024]");
  if (stall_close_after < std::chrono::milliseconds(100)) fail("stall_close_after must be >= 100 ms");
  if (max_clients < 1) fail("max_clients must be >= 1");
  if (!token.empty() && token.size() < 16) fail("a token must have at least 16 characters");
}

std::string random_web_token() {
  std::random_device rd;  // getrandom(2) on Linux
  std::string t;
  char hex[9];
  for (int i = 0; i < 4; ++i) {
    std::snprintf(hex, sizeof hex, "%08x", static_cast<unsigned>(rd()));
    t.append(hex);
  }
  return t;
}

namespace {

// Compares without an early exit, so the time taken does not tell how much of a guess was right.
bool same_token(std::string_view given, std::string_view expected) {
  if (given.size() != expected.size() || expected.empty()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < given.size(); ++i)
    diff |= static_cast<unsigned char>(given[i] ^ expected[i]);
  return diff == 0;
}

core::IpAddress to_ip(const asio::ip::address& a) {
  if (a.is_v4()) return core::IpAddress::v4(a.to_v4().to_uint());
  return core::IpAddress::v6(a.to_v6().to_bytes()).unmapped();
}

// The page's files, read once at start: the server never opens a path a request names.
struct File {
  std::string body;
  std::string mime;
};

std::map<std::string, File> load_files(const std::string& root) {
  static const std::array<std::pair<const char*, const char*>, 4> names{{
      {"index.html", "text/html; charset=utf-8"},
      {"app.js", "text/javascript; charset=utf-8"},
      {"style.css", "text/css; charset=utf-8"},
      {"three.module.js", "text/javascript; charset=utf-8"},
  }};
  std::map<std::string, File> files;
  for (const auto& [name, mime] : names) {
    const std::string path = root + "/" + name;
    std::ifstream in(path, std::ios::binary);
    if (!in)
      throw IoError("ve_station --web: cannot read " + path +
                    " (the build copies the page there: target ve_station_web; three.js comes from "
                    "ve_station/web/node_modules, which tools/install-deps.sh fills with npm ci)");
    std::ostringstream s;
    s << in.rdbuf();
    files["/" + std::string(name)] = File{s.str(), mime};
  }
  files["/"] = files["/index.html"];
  return files;
}

// "token" from "/ws?token=abc&x=1"; "" when absent.
std::string query_value(std::string_view target, std::string_view key) {
  const auto q = target.find('?');
  if (q == std::string_view::npos) return "";
  std::string_view rest = target.substr(q + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    const auto eq = pair.find('=');
    if (eq != std::string_view::npos && pair.substr(0, eq) == key) return std::string(pair.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return "";
}

std::string_view path_of(std::string_view target) { return target.substr(0, target.find('?')); }

// A loopback listener only answers to loopback host names: a web page elsewhere that
// re-points its own name at 127.0.0.1 (DNS rebinding) is not served.
bool loopback_host(std::string_view host) {
  std::string_view name = host;
  if (!name.empty() && name.front() == '[') {
    name = name.substr(1, name.find(']') == std::string_view::npos ? name.size() : name.find(']') - 1);
  } else if (const auto colon = name.rfind(':'); colon != std::string_view::npos) {
    name = name.substr(0, colon);
  }
  if (name == "localhost") return true;
  const auto ip = core::IpAddress::parse(name);
  return ip && core::AddressAllowList{}.allows(*ip);
}

struct Counters {
  std::atomic<std::uint64_t> http_requests{0}, peers_refused{0}, clients_now{0}, clients_total{0}, frames_sent{0},
      frames_dropped{0}, clients_closed_slow{0}, commands{0}, commands_refused{0};
};

class WsSession;

// What the sessions share with the server. Touched on the I/O thread only, except the
// counters (atomics) and the constant parts.
struct Shared {
  WebServerConfig config;
  std::string token;
  std::map<std::string, File> files;
  WebServer::CommandSink sink;
  Counters counters;
  asio::io_context* ioc = nullptr;
  std::vector<std::weak_ptr<WsSession>> sessions;
  bool loopback_listener = true;
};

http::response<http::string_body> make_response(const http::request<http::string_body>& req, http::status status,
                                                std::string body, const std::string& mime) {
  http::response<http::string_body> res{status, req.version()};
  res.set(http::field::server, "telementor-ve_station");
  res.set(http::field::content_type, mime);
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.set("Content-Security-Policy",
          "default-src 'self'; script-src 'self'; style-src 'self'; connect-src 'self'; img-src 'self' data:");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket socket, Shared& shared, bool rights)
      : ws_(std::move(socket)), shared_(shared), rights_(rights) {}

  void run(http::request<http::string_body> req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(4096);
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  /// A frame for this page; dropped (and counted) while the page is behind.
  void push_frame(const std::shared_ptr<const std::string>& frame) {
    if (!open_) return;
    if (frames_queued_ >= shared_.config.max_queued_frames) {
      shared_.counters.frames_dropped.fetch_add(1, std::memory_order_relaxed);
      if (Clock::now() - last_progress_ > shared_.config.stall_close_after) {
        shared_.counters.clients_closed_slow.fetch_add(1, std::memory_order_relaxed);
        close_now();
      }
      return;
    }
    ++frames_queued_;
    queue_.push_back({frame, true});
    if (!writing_) write_next();
  }

  /// A reply to one of this page's commands (never dropped; at most a few in flight).
  void push_reply(std::uint64_t id, bool ok, const std::string& text) {
    if (in_flight_ > 0) --in_flight_;
    send_control({{"type", "reply"}, {"id", id}, {"ok", ok}, {"text", text}});
  }

  void close_now() {
    if (!open_) return;
    mark_closed();
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
    beast::get_lowest_layer(ws_).close();
  }

 private:
  struct Out {
    std::shared_ptr<const std::string> text;
    bool frame;
  };

  void on_accept(beast::error_code ec) {
    if (ec) return;
    open_ = true;
    last_progress_ = Clock::now();
    shared_.counters.clients_now.fetch_add(1, std::memory_order_relaxed);
    shared_.counters.clients_total.fetch_add(1, std::memory_order_relaxed);
    shared_.sessions.push_back(weak_from_this());
    send_control({{"type", "hello"},
                  {"commands", rights_},
                  {"read_only_reason", rights_ ? "" : (shared_.config.commands ? "no valid token in the page's URL"
                                                                               : "an observer station is read-only")},
                  {"frame_rate_hz", shared_.config.frame_rate_hz}});
    read();
  }

  void mark_closed() {
    if (!open_) return;
    open_ = false;
    shared_.counters.clients_now.fetch_sub(1, std::memory_order_relaxed);
  }

  void read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    if (ec) {
      mark_closed();
      return;
    }
    const std::string text = beast::buffers_to_string(in_.data());
    in_.consume(in_.size());
    on_message(text);
    if (open_) read();
  }

  void on_message(const std::string& text) {
    const nlohmann::json msg = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (!msg.is_object() || msg.value("type", std::string()) != "command" || !msg.contains("line") ||
        !msg["line"].is_string() || !msg.contains("id") || !msg["id"].is_number_unsigned()) {
      shared_.counters.commands_refused.fetch_add(1, std::memory_order_relaxed);
      send_control({{"type", "reply"}, {"id", nullptr}, {"ok", false},
                    {"text", "expected {\"type\":\"command\",\"id\":N,\"line\":\"...\"}"}});
      return;
    }
    const auto id = msg["id"].get<std::uint64_t>();
    const auto line = msg["line"].get<std::string>();
    auto refuse = [&](const std::string& why) {
      shared_.counters.commands_refused.fetch_add(1, std::memory_order_relaxed);
      send_control({{"type", "reply"}, {"id", id}, {"ok", false}, {"text", why}});
    };
    if (!rights_) {
      refuse(std::string("refused: read-only page (") +
             (shared_.config.commands ? "no valid token in its URL" : "an observer station takes no commands") + ")");
      return;
    }
    if (line.size() > 200) return refuse("refused: a command line is at most 200 characters");
    if (in_flight_ >= 4) return refuse("refused: busy (4 commands of this page are waiting for the HRTC)");
    ++in_flight_;
    std::weak_ptr<WsSession> weak = weak_from_this();
    asio::io_context* ioc = shared_.ioc;
    const std::string ok_prefix = "'" + line + "': ok";
    const std::string err = shared_.sink(line, [weak, ioc, id, ok_prefix](const std::string& result) {
      asio::post(*ioc, [weak, id, ok_prefix, result] {
        if (auto s = weak.lock()) s->push_reply(id, result.rfind(ok_prefix, 0) == 0, result);
      });
    });
    if (!err.empty()) {
      --in_flight_;
      return refuse("refused: " + err);
    }
    shared_.counters.commands.fetch_add(1, std::memory_order_relaxed);
  }

  void send_control(const nlohmann::json& j) {
    if (!open_) return;
    // Replies are a few per command; a page that lets dozens pile up is stalled.
    if (queue_.size() > shared_.config.max_queued_frames + 32) {
      shared_.counters.clients_closed_slow.fetch_add(1, std::memory_order_relaxed);
      close_now();
      return;
    }
    queue_.push_back({std::make_shared<const std::string>(j.dump()), false});
    if (!writing_) write_next();
  }

  void write_next() {
    writing_ = true;
    ws_.text(true);
    ws_.async_write(asio::buffer(*queue_.front().text),
                    [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
  }

  void on_write(beast::error_code ec) {
    writing_ = false;
    if (ec) {
      mark_closed();
      queue_.clear();
      return;
    }
    if (queue_.front().frame) {
      --frames_queued_;
      shared_.counters.frames_sent.fetch_add(1, std::memory_order_relaxed);
    }
    queue_.pop_front();
    last_progress_ = Clock::now();
    if (open_ && !queue_.empty()) write_next();
  }

  websocket::stream<beast::tcp_stream> ws_;
  Shared& shared_;
  const bool rights_;
  beast::flat_buffer in_;
  std::deque<Out> queue_;
  std::size_t frames_queued_ = 0;
  std::size_t in_flight_ = 0;
  bool writing_ = false;
  bool open_ = false;
  Clock::time_point last_progress_{};
};

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Shared& shared) : stream_(std::move(socket)), shared_(shared) {}

  void run() {
    parser_.emplace();
    parser_->header_limit(8192);
    parser_->body_limit(4096);
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

 private:
  void on_read(beast::error_code ec) {
    if (ec) {
      beast::error_code ignored;
      stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      return;
    }
    shared_.counters.http_requests.fetch_add(1, std::memory_order_relaxed);
    http::request<http::string_body> req = parser_->release();
    const std::string target(req.target());
    const std::string host(req[http::field::host]);
    if (shared_.loopback_listener && !loopback_host(host))
      return send(make_response(req, http::status::misdirected_request, "this station answers to loopback names only\n",
                                "text/plain"));
    if (websocket::is_upgrade(req)) return upgrade(std::move(req), target, host);
    if (req.method() != http::verb::get && req.method() != http::verb::head)
      return send(make_response(req, http::status::method_not_allowed, "GET only\n", "text/plain"));
    const auto it = shared_.files.find(std::string(path_of(target)));
    if (it == shared_.files.end())
      return send(make_response(req, http::status::not_found, "not found\n", "text/plain"));
    auto res = make_response(req, http::status::ok, req.method() == http::verb::head ? "" : it->second.body,
                             it->second.mime);
    if (req.method() == http::verb::head) res.content_length(it->second.body.size());
    send(std::move(res));
  }

  void upgrade(http::request<http::string_body> req, const std::string& target, const std::string& host) {
    if (path_of(target) != "/ws")
      return send(make_response(req, http::status::not_found, "the WebSocket is /ws\n", "text/plain"));
    // A page from another site in the same browser must not read or drive the station.
    const std::string origin(req[http::field::origin]);
    if (!origin.empty() && origin != "http://" + host)
      return send(make_response(req, http::status::forbidden, "cross-origin WebSocket refused\n", "text/plain"));
    if (shared_.counters.clients_now.load() >= shared_.config.max_clients)
      return send(make_response(req, http::status::service_unavailable, "too many pages open\n", "text/plain"));
    const bool rights = shared_.config.commands && same_token(query_value(target, "token"), shared_.token);
    stream_.expires_never();
    tcp::socket socket = stream_.release_socket();
    // Frames are small writes back to back: with Nagle's algorithm one waits for the page's
    // delayed ACK (40 ms on Linux) whenever the previous one is unacknowledged. That was the
    // 37 ms DDS-to-socket p99 of ve_web_load (docs/ve_station.md).
    // And a fixed send buffer: autotuned, the kernel takes up to tcp_wmem's max (4 MB) from
    // a page that stopped reading, 10+ s of frames, before the page's queue below ever fills
    // and the page is seen stalled. 128 KB (the kernel doubles it) is about 1 s of frames.
    beast::error_code opt_ec;  // best effort, both: a socket without them still works
    socket.set_option(tcp::no_delay(true), opt_ec);
    socket.set_option(asio::socket_base::send_buffer_size(128 * 1024), opt_ec);
    std::make_shared<WsSession>(std::move(socket), shared_, rights)->run(std::move(req));
  }

  void send(http::response<http::string_body> res) {
    auto sp = std::make_shared<http::response<http::string_body>>(std::move(res));
    http::async_write(stream_, *sp, [self = shared_from_this(), sp](beast::error_code ec, std::size_t) {
      if (ec || !sp->keep_alive()) {
        beast::error_code ignored;
        self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
        return;
      }
      self->run();
    });
  }

  beast::tcp_stream stream_;
  Shared& shared_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
};

}  // namespace

struct WebServer::Impl {
  // Declared before the io_context: handlers still queued when it is destroyed hold
  // sessions that refer to this state.
  Shared shared;
  FrameSource frames;
  asio::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::thread io_thread, push_thread;
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stopping = false;
  bool started = false;

  void accept() {
    acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
      if (ec) {
        if (ec == asio::error::operation_aborted || !acceptor.is_open()) return;
        accept();
        return;
      }
      beast::error_code peer_ec;
      const auto peer = socket.remote_endpoint(peer_ec);
      const bool allowed = !peer_ec && (core::AddressAllowList{}.allows(to_ip(peer.address())) ||
                                        shared.config.allowed_peers.allows(to_ip(peer.address())));
      if (allowed) {
        std::make_shared<HttpSession>(std::move(socket), shared)->run();
      } else {
        shared.counters.peers_refused.fetch_add(1, std::memory_order_relaxed);
        socket.close(peer_ec);
      }
      accept();
    });
  }

  void broadcast(std::shared_ptr<const std::string> frame) {
    auto& list = shared.sessions;
    list.erase(std::remove_if(list.begin(), list.end(), [](const auto& w) { return w.expired(); }), list.end());
    for (const auto& w : list)
      if (auto s = w.lock()) s->push_frame(frame);
  }

  // A frame at most every `period` (the rate limit), sent as soon as news comes after that;
  // without news, one a period later anyway (frame_rate_hz / 2 while the scene is still). A
  // timer alone adds up to a period (10 ms at 100 Hz) between a pose's arrival and its
  // frame: the DDS-to-socket latency p99 (ve_web_load). With no doorbell: the timer.
  void push_loop() {
    const auto period = std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(1.0 / shared.config.frame_rate_hz));
    core::Doorbell* news = shared.config.news;
    std::uint32_t seen = news != nullptr ? news->token() : 0;
    std::unique_lock lock(stop_mutex);
    while (!stopping) {
      const auto sent = Clock::now();
      lock.unlock();
      // Taken before the frame is built: news while it is built makes the next one due.
      if (news != nullptr) seen = news->token();
      auto frame = std::make_shared<const std::string>(frames());
      asio::post(ioc, [this, frame = std::move(frame)]() mutable { broadcast(std::move(frame)); });
      lock.lock();
      // The rate limit; after a stall (now past it) no burst: one frame, then the limit.
      if (stop_cv.wait_until(lock, sent + period, [this] { return stopping; })) break;
      if (news == nullptr || Clock::now() >= sent + 2 * period) continue;
      // Up to one more period for news (the futex wait; stop() rings the bell too).
      lock.unlock();
      if (!news->pending(seen))
        news->wait(seen, std::chrono::duration_cast<core::Nanos>(sent + 2 * period - Clock::now()));
      lock.lock();
    }
  }
};

WebServer::WebServer(WebServerConfig config, FrameSource frames, CommandSink commands)
    : impl_(std::make_unique<Impl>()) {
  config.validate();
  if (!frames || !commands) throw InvalidArgument("ve_station --web: a frame source and a command sink are required");
  Shared& sh = impl_->shared;
  sh.token = config.token.empty() ? random_web_token() : config.token;
  sh.files = load_files(config.root);
  sh.sink = std::move(commands);
  sh.ioc = &impl_->ioc;
  const auto ip = core::IpAddress::parse(config.address);
  sh.loopback_listener = core::AddressAllowList{}.allows(*ip);
  sh.config = std::move(config);
  impl_->frames = std::move(frames);

  beast::error_code ec;
  const tcp::endpoint ep{asio::ip::make_address(sh.config.address, ec), sh.config.port};
  auto& acc = impl_->acceptor;
  auto fail = [&](const char* what) {
    throw IoError("ve_station --web " + sh.config.address + ":" + std::to_string(sh.config.port) + ": " + what +
                  ": " + ec.message());
  };
  if (ec) fail("address");
  if (acc.open(ep.protocol(), ec)) fail("socket");
  if (acc.set_option(asio::socket_base::reuse_address(true), ec)) fail("SO_REUSEADDR");
  if (acc.bind(ep, ec)) fail("bind");
  if (acc.listen(asio::socket_base::max_listen_connections, ec)) fail("listen");
}

WebServer::~WebServer() { stop(); }

void WebServer::start() {
  if (impl_->started) return;
  impl_->started = true;
  impl_->accept();
  impl_->io_thread = std::thread([this] { impl_->ioc.run(); });
  impl_->push_thread = std::thread([this] { impl_->push_loop(); });
}

void WebServer::stop() {
  {
    std::lock_guard lock(impl_->stop_mutex);
    if (impl_->stopping) return;
    impl_->stopping = true;
  }
  impl_->stop_cv.notify_all();
  if (impl_->shared.config.news != nullptr) impl_->shared.config.news->ring();
  if (impl_->push_thread.joinable()) impl_->push_thread.join();
  asio::post(impl_->ioc, [this] {
    beast::error_code ec;
    impl_->acceptor.close(ec);
    for (const auto& w : impl_->shared.sessions)
      if (auto s = w.lock()) s->close_now();
  });
  if (impl_->io_thread.joinable()) {
    // Lets the closes run, then ends whatever is still pending (a half-open handshake).
    const auto deadline = Clock::now() + std::chrono::milliseconds(200);
    while (Clock::now() < deadline && impl_->shared.counters.clients_now.load() > 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    impl_->ioc.stop();
    impl_->io_thread.join();
  }
}

std::uint16_t WebServer::port() const noexcept {
  beast::error_code ec;
  const auto ep = impl_->acceptor.local_endpoint(ec);
  return ec ? 0 : ep.port();
}

const std::string& WebServer::token() const noexcept { return impl_->shared.token; }

std::string WebServer::url(bool with_token) const {
  const auto& cfg = impl_->shared.config;
  std::string host = cfg.address;
  if (host == "0.0.0.0" || host == "::") {
    char name[256] = {};
    host = ::gethostname(name, sizeof name - 1) == 0 ? std::string(name) : std::string("HOST");
  } else if (host.find(':') != std::string::npos) {
    host = "[" + host + "]";
  }
  std::string u = "http://" + host + ":" + std::to_string(port()) + "/";
  if (with_token && cfg.commands) u.append("?token=").append(impl_->shared.token);
  return u;
}

WebServerStats WebServer::stats() const noexcept {
  const Counters& c = impl_->shared.counters;
  return {c.http_requests.load(),  c.peers_refused.load(),       c.clients_now.load(),
          c.clients_total.load(),  c.frames_sent.load(),         c.frames_dropped.load(),
          c.clients_closed_slow.load(), c.commands.load(),       c.commands_refused.load()};
}

}  // namespace telementor::ve_station
