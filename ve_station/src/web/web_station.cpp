#include <telementor/ve_station/web_station.hpp>

#include "telementor/error.hpp"

#include <telementor/ve_station/scene_bus.hpp>
#include <telementor/ve_station/ve_station.hpp>
#include <telementor/ve_station/web_frame.hpp>

#include <atomic>
#include <filesystem>
#include <fstream>

namespace telementor::ve_station {

std::string default_web_root() { return TELEMENTOR_WEB_ROOT; }

std::pair<std::string, std::uint16_t> parse_listen_address(const std::string& text) {
  auto fail = [&](const std::string& why) { throw UsageError("--web '" + text + "': " + why); };
  std::string host, port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find("]:");
    if (close == std::string::npos) fail("expected [IPv6]:PORT");
    host = text.substr(1, close - 1);
    port = text.substr(close + 2);
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0 || text.find(':') != colon) fail("expected ADDR:PORT, e.g. 127.0.0.1:8080");
    host = text.substr(0, colon);
    port = text.substr(colon + 1);
  }
  if (!core::IpAddress::parse(host)) fail("'" + host + "' is not an IPv4 or IPv6 literal");
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(port) > 65535)
    fail("port must be 0..65535 (0: any free one)");
  return {host, static_cast<std::uint16_t>(std::stoul(port))};
}

std::unique_ptr<WebServer> start_station_web(VeStation& station, const WebOptions& options) {
  WebServerConfig c;
  std::tie(c.address, c.port) = parse_listen_address(options.listen);
  c.root = options.root.empty() ? default_web_root() : options.root;
  c.allowed_peers = options.allow.empty() ? core::AddressAllowList{std::vector<core::IpNetwork>{}}
                                          : core::AddressAllowList::from_strings(options.allow, "--web-allow");
  c.commands = !station.config().observe;
  c.frame_rate_hz = options.frame_rate_hz;
  c.token = options.token;
  c.news = &station.changes();
  auto seq = std::make_shared<std::atomic<std::uint64_t>>(0);
  // The server's own counters go into its frames (set once it exists; frames start after).
  auto self = std::make_shared<std::atomic<const WebServer*>>(nullptr);
  auto server = std::make_unique<WebServer>(
      std::move(c),
      [&station, seq, self] {
        const auto& cfg = station.config();
        const WebStationInfo info{cfg.observe ? std::string("observer") : std::string(core::to_string(cfg.role)),
                                  cfg.name, cfg.observe, station.hrtc_connected()};
        nlohmann::json j = scene_frame_json(station.snapshot(), info, ++*seq, monotonic_now_ns());
        if (const WebServer* s = self->load(std::memory_order_acquire)) j["web"] = web_stats_json(s->stats());
        return j.dump();
      },
      [&station](const std::string& line, std::function<void(const std::string&)> reply) {
        return station.submit(line, std::move(reply));
      });
  self->store(server.get(), std::memory_order_release);
  server->start();
  if (!options.url_file.empty()) {
    // Written whole, then renamed: a reader never sees half a URL.
    const std::filesystem::path tmp = options.url_file + ".tmp";
    std::ofstream(tmp) << server->url(true) << "\n";
    std::error_code ec;
    std::filesystem::rename(tmp, options.url_file, ec);
    if (ec) throw IoError("ve_station --web-url-file " + options.url_file + ": " + ec.message());
  }
  return server;
}

}  // namespace telementor::ve_station
