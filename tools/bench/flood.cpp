// A forged-datagram flooder for the flood campaign (tools/flood_campaign.py, issue 19): sends
// datagrams that carry the PEER's source address (a raw IPv4 socket with our own IP and UDP
// headers, so the victim's connected socket lets them in) at a paced rate, for a duration.
// Each is a well-formed authenticated-link header (magic, version, the peer's sender id,
// the session and key id) with a fresh, increasing sequence number above anything genuine,
// a random payload and a random tag: it passes every cheap check and costs the victim one
// MAC verification, the most expensive rejection there is (docs/security.md).
//
//   flood --to 127.0.0.1:40002 --from 127.0.0.1:40001 --rate 250000 --duration 5s
//         [--session-id 1] [--key-id 1] [--sender mentor] [--payload 120] [--batch 64]
//
// Needs CAP_NET_RAW (root). Prints one JSON object: sent, send_errors, the achieved rate and
// the flooder's own CPU time, so the campaign can say whether the sender kept up.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/ip.h>
#include <netinet/udp.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "telementor/core/command_line.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/core/role.hpp"
#include "telementor/core/transport.hpp"
#include "telementor/error.hpp"
#include "telementor/security/authenticator.hpp"

namespace {

using telementor::core::Endpoint;

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void put_be(std::uint8_t* p, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i, v >>= 8) p[i] = static_cast<std::uint8_t>(v & 0xff);
}

struct Packet {
  std::array<std::uint8_t, 1500> bytes{};
  std::size_t size = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Forged-datagram flooder with the peer's source address (raw socket; root)"};
  std::string to_s, from_s, duration_s = "5s", sender_s = "mentor";
  double rate = 250'000;
  std::uint32_t session_id = 1, key_id = 1;
  std::size_t payload = 120, batch = 64;
  app.add_option("--to", to_s, "victim address:port")->required();
  app.add_option("--from", from_s, "forged source address:port (the victim's peer)")->required();
  app.add_option("--rate", rate, "datagrams per second")->check(CLI::Range(1.0, 1e7));
  app.add_option("--duration", duration_s, "how long, with a unit (5s)");
  app.add_option("--session-id", session_id, "the session id in the forged header");
  app.add_option("--key-id", key_id, "the key id in the forged header");
  app.add_option("--sender", sender_s, "whose sender id to forge: mentor | trainee");
  app.add_option("--payload", payload, "payload bytes between header and tag")->check(CLI::Range(0, 1400));
  app.add_option("--batch", batch, "datagrams per sendmmsg")->check(CLI::Range(1, 1024));
  if (const auto code = telementor::core::parse_command_line(app, argc, argv, "flood")) return *code;
  try {
    const Endpoint to = Endpoint::parse(to_s);
    const Endpoint from = Endpoint::parse(from_s);
    std::string why;
    const auto duration = telementor::core::parse_duration(duration_s, {.allow_zero = false}, &why);
    if (!duration) throw telementor::UsageError("--duration: " + why);
    const auto sender = telementor::core::parse_role(sender_s);
    if (!sender || (*sender != telementor::core::Role::mentor && *sender != telementor::core::Role::trainee))
      throw telementor::UsageError("--sender: expected mentor or trainee, got '" + sender_s + "'");
    namespace sec = telementor::security;

    // Pacing naps of 50 µs: the default 50 µs timer slack would double them.
    (void)::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    const int fd = ::socket(AF_INET, SOCK_RAW, IPPROTO_RAW);
    if (fd < 0) throw telementor::IoError(std::string("raw socket (needs root / CAP_NET_RAW): ") + std::strerror(errno));
    const int on = 1, sndbuf = 8 << 20;
    (void)::setsockopt(fd, IPPROTO_IP, IP_HDRINCL, &on, sizeof on);
    (void)::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_addr.s_addr = htonl(to.address);
    dst.sin_port = 0;  // raw(7): the port is in our UDP header, not here

    // One packet per batch slot, rewritten per send: new sequence, new random payload and tag.
    std::vector<Packet> packets(batch);
    std::vector<mmsghdr> msgs(batch);
    std::vector<iovec> iov(batch);
    std::mt19937_64 rng(0x5eed);
    const std::size_t udp_len = sizeof(udphdr) + sec::kHeaderBytes + payload + sec::kTagBytes;
    const std::size_t total = sizeof(iphdr) + udp_len;
    for (std::size_t i = 0; i < batch; ++i) {
      Packet& p = packets[i];
      p.size = total;
      auto* ip = reinterpret_cast<iphdr*>(p.bytes.data());
      ip->version = 4;
      ip->ihl = 5;
      ip->ttl = 64;
      ip->protocol = IPPROTO_UDP;
      ip->tot_len = htons(static_cast<std::uint16_t>(total));
      ip->saddr = htonl(from.address);
      ip->daddr = htonl(to.address);  // id and checksum: filled in by the kernel (IP_HDRINCL)
      auto* udp = reinterpret_cast<udphdr*>(p.bytes.data() + sizeof(iphdr));
      udp->source = htons(from.port);
      udp->dest = htons(to.port);
      udp->len = htons(static_cast<std::uint16_t>(udp_len));
      udp->check = 0;  // none (allowed for IPv4)
      std::uint8_t* h = p.bytes.data() + sizeof(iphdr) + sizeof(udphdr);
      h[0] = static_cast<std::uint8_t>(sec::kMagic[0]);
      h[1] = static_cast<std::uint8_t>(sec::kMagic[1]);
      h[2] = sec::kWireVersion;
      h[3] = static_cast<std::uint8_t>(*sender);
      put_be(h + 4, session_id, 4);
      put_be(h + 8, key_id, 4);
      iov[i] = {p.bytes.data(), p.size};
      msgs[i].msg_hdr.msg_name = &dst;
      msgs[i].msg_hdr.msg_namelen = sizeof dst;
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    // Above any genuine sequence (those start at the sender's wall-clock µs): every forgery
    // is "new" to the replay window and reaches the MAC.
    std::uint64_t sequence = std::uint64_t{1} << 62;

    const double cpu0 = cpu_s();
    const std::int64_t t0 = monotonic_ns();
    const std::int64_t end = t0 + duration->count();
    std::uint64_t sent = 0, errors = 0, would_block = 0;
    int last_errno = 0;
    for (;;) {
      const std::int64_t now = monotonic_ns();
      if (now >= end) break;
      // Paced: as many as the rate allows by now, a batch at a time; sleep when ahead.
      const auto due = static_cast<std::uint64_t>(static_cast<double>(now - t0) * 1e-9 * rate);
      if (due <= sent) {
        const timespec nap{0, 50'000};
        nanosleep(&nap, nullptr);
        continue;
      }
      const std::size_t n = std::min<std::uint64_t>(batch, due - sent);
      for (std::size_t i = 0; i < n; ++i) {
        std::uint8_t* h = packets[i].bytes.data() + sizeof(iphdr) + sizeof(udphdr);
        put_be(h + 12, ++sequence, 8);
        std::uint8_t* body = h + sec::kHeaderBytes;
        for (std::size_t k = 0; k + 8 <= payload + sec::kTagBytes; k += 8) put_be(body + k, rng(), 8);
      }
      const int r = ::sendmmsg(fd, msgs.data(), static_cast<unsigned>(n), 0);
      if (r < 0) {
        if (errno == EAGAIN || errno == ENOBUFS) {
          ++would_block;
        } else {
          ++errors;
          last_errno = errno;
        }
        sent += n;  // counted as attempted: pacing does not try to make up for them
        continue;
      }
      sent += static_cast<std::uint64_t>(r);
    }
    const double wall = 1e-9 * static_cast<double>(monotonic_ns() - t0);
    ::close(fd);
    nlohmann::ordered_json out = {{"attempted", sent},
                                  {"send_would_block_batches", would_block},
                                  {"send_errors", errors},
                                  {"last_errno", last_errno},
                                  {"seconds", wall},
                                  {"rate_per_s", static_cast<double>(sent) / wall},
                                  {"cpu_s", cpu_s() - cpu0},
                                  {"datagram_bytes", udp_len - sizeof(udphdr)}};
    std::cout << out.dump() << "\n";
    return 0;
  } catch (const telementor::Error& e) {
    std::cerr << "flood: " << e.what() << "\n";
    return telementor::exit_code(e);
  }
}
