#pragma once
// The VE station's web page server (issue 18): HTTP for the page's files and one WebSocket
// per page, on Boost.Beast, on one I/O thread of its own plus one push thread. Frames (JSON
// text from the FrameSource) are pushed to every page at most frame_rate_hz times a second:
// as soon as the scene changes (the `news` doorbell rings: a pose or an HRTC status came in)
// once 1/frame_rate_hz has passed since the last frame, and one more 1/frame_rate_hz later
// when nothing changes (frame_rate_hz / 2 for a still scene: liveness); a page sends
// commands as {"type":"command","id":N,"line":"predictor kf4"} and gets
// {"type":"reply","id":N,"ok":bool,"text":...} back.
//
// Access (docs/security.md, "The web page"): a peer must be on loopback or in allowed_peers;
// commands need the per-run token in the page's URL (?token=...) and a server built with
// commands = true (a site station; an observer is read-only); a WebSocket from a page of
// another origin is refused. A page that reads too slowly has frames dropped for it (counted)
// and is closed once it has written nothing for stall_close_after: a slow page never holds
// the station up, and its queue never exceeds max_queued_frames. Page sockets are
// TCP_NODELAY (no frame waits for a delayed ACK) with a fixed 128 KB send buffer (the kernel
// holds about 1 s of frames for a page, not the autotuned 4 MB).
// Not real-time code; the servo never waits on it (it runs in the VE station process).

#include <telementor/core/allow_list.hpp>
#include <telementor/core/doorbell.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace telementor::ve_station {

struct WebServerConfig {
  std::string address = "127.0.0.1";  ///< IPv4 or IPv6 literal to listen on
  std::uint16_t port = 0;             ///< 0: a free one (see WebServer::port())
  std::string root;                   ///< directory with the page's files (index.html, app.js, three.module.js...)
  /// Peers allowed besides loopback; needed (non-empty) when `address` is not a loopback one.
  core::AddressAllowList allowed_peers{std::vector<core::IpNetwork>{}};
  bool commands = true;               ///< false: read-only (observer)
  std::string token;                  ///< command rights; empty: a fresh random one per run
  double frame_rate_hz = 100.0;       ///< frames pushed per second, at most (30..500)
  /// Rung by the producer when the scene changed (VeStation::changes()); nullptr: frames go
  /// out on the timer only, up to 1/frame_rate_hz after the change. Outlives the server.
  core::Doorbell* news = nullptr;
  std::size_t max_queued_frames = 8;  ///< per page; a frame beyond is dropped for that page
  std::chrono::milliseconds stall_close_after{2000};  ///< a page with frames pending and none written for this long is closed
  std::size_t max_clients = 64;       ///< WebSocket pages at once; more are refused (503)

  /// Throws telementor::InvalidArgument naming the field.
  void validate() const;
};

/// Counters since start; any thread.
struct WebServerStats {
  std::uint64_t http_requests = 0;
  std::uint64_t peers_refused = 0;      ///< not on loopback nor in the allow-list
  std::uint64_t clients_now = 0;        ///< open WebSockets
  std::uint64_t clients_total = 0;
  std::uint64_t frames_sent = 0;        ///< frames written, summed over pages
  std::uint64_t frames_dropped = 0;     ///< frames not queued for a page that was behind
  std::uint64_t clients_closed_slow = 0;
  std::uint64_t commands = 0;           ///< commands handed to the station
  std::uint64_t commands_refused = 0;   ///< no rights, malformed, or refused by the parser
};

class WebServer {
 public:
  /// The newest frame as JSON text; called on the push thread once per frame.
  using FrameSource = std::function<std::string()>;
  /// Hands a command line to the station (VeStation::submit): "" when sent (the outcome comes
  /// through `reply`, from any thread), else why the line was refused.
  using CommandSink = std::function<std::string(const std::string& line, std::function<void(const std::string&)> reply)>;

  /// Binds and listens (throws telementor::IoError or InvalidArgument); serves after start().
  WebServer(WebServerConfig config, FrameSource frames, CommandSink commands);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  void start();
  /// Closes every page and joins the threads; idempotent.
  void stop();

  [[nodiscard]] std::uint16_t port() const noexcept;
  /// The page's URL; with_token adds the command token (only where commands are on).
  [[nodiscard]] std::string url(bool with_token) const;
  [[nodiscard]] const std::string& token() const noexcept;
  [[nodiscard]] WebServerStats stats() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A fresh 128-bit token as 32 hex digits (from the kernel's random source).
[[nodiscard]] std::string random_web_token();

}  // namespace telementor::ve_station
