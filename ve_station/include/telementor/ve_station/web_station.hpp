#pragma once
// `ve_station --web ADDR:PORT`: the web page server wired to a VeStation (frames from its
// snapshot, commands through VeStation::submit, the terminal view's parser and checks).
// Setup code: throws telementor::UsageError / InvalidArgument / IoError.

#include <telementor/ve_station/web_server.hpp>

#include <memory>
#include <string>
#include <vector>

namespace telementor::ve_station {

class VeStation;

struct WebOptions {
  std::string listen;                ///< "ADDR:PORT", "[v6]:PORT"; port 0 = any free one
  std::string root;                  ///< the page's files; empty = the build tree's copy
  std::vector<std::string> allow;    ///< peers besides loopback (core::AddressAllowList entries)
  double frame_rate_hz = 100.0;
  std::string token;                 ///< command token; empty = a fresh one (WebServerConfig::token)
  std::string url_file;              ///< when set, the page's URL (with the token) is written here once it listens
};

/// The build tree's copy of the page (ve_station_web target).
[[nodiscard]] std::string default_web_root();

/// "127.0.0.1:8080" → {"127.0.0.1", 8080}; "[::1]:0" → {"::1", 0}. Throws UsageError.
[[nodiscard]] std::pair<std::string, std::uint16_t> parse_listen_address(const std::string& text);

/// Builds, binds and starts the server for `station` (which must outlive it).
[[nodiscard]] std::unique_ptr<WebServer> start_station_web(VeStation& station, const WebOptions& options);

}  // namespace telementor::ve_station
