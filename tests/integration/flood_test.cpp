// A flood at the trainee's haptic port during a live session: 10^5 datagrams of random bytes,
// forgeries (well-formed headers, random tags), datagrams of another session and of an
// unknown key, and replays of genuine mentor datagrams captured on the wire, plus some from
// a stranger's address. Both hrtcs must stay up, the trainee must keep tracking with its
// force inside the device limit, no forged or replayed datagram may be accepted, and the
// trainee's drop counters must account for the flood by reason.
//
// The mentor and the trainee talk through a relay in this process (their peer address is
// the relay's socket), which forwards both directions and keeps a copy of what the mentor
// sends: those copies are the replays, and the flood leaves from the relay's socket so that
// it comes from the address the trainee expects (otherwise the socket turns it away before
// the authenticator ever sees it).
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>
#include <random>

#include "process.hpp"
#include "session.hpp"
#include "telementor/hrtc/report.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/security/authenticator.hpp"

using namespace telementor::integration;

namespace {

constexpr std::uint32_t kSessionId = 0x5e55'1077;
constexpr std::uint32_t kKeyId = 1;

sockaddr_in loopback(std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  return a;
}

int bound_udp_socket(std::uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) throw std::runtime_error("socket() failed");
  const sockaddr_in a = loopback(port);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) throw std::runtime_error("bind failed");
  const int buf = 1 << 20;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
  timeval tv{0, 50'000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  return fd;
}

std::uint64_t be64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = v << 8 | p[i];
  return v;
}
void put_be32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 3; i >= 0; --i, v >>= 8) p[i] = static_cast<std::uint8_t>(v);
}
void put_be64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 7; i >= 0; --i, v >>= 8) p[i] = static_cast<std::uint8_t>(v);
}

// Forwards mentor <-> trainee on one socket and records what the mentor sent.
class Relay {
 public:
  Relay(std::uint16_t port, std::uint16_t mentor, std::uint16_t trainee)
      : fd_(bound_udp_socket(port)), mentor_(loopback(mentor)), trainee_(loopback(trainee)) {
    thread_ = std::thread([this] { run(); });
  }
  ~Relay() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
  }
  // Sends to the trainee from the relay's address (thread-safe next to the forwarding).
  void send_to_trainee(const std::uint8_t* data, std::size_t n) {
    while (::sendto(fd_, data, n, 0, reinterpret_cast<const sockaddr*>(&trainee_), sizeof trainee_) < 0 &&
           errno == EAGAIN) {
      std::this_thread::yield();
    }
  }
  // The newest `n` datagrams the mentor sent (fewer at the start).
  std::vector<std::vector<std::uint8_t>> latest(std::size_t n) {
    std::lock_guard<std::mutex> l(mutex_);
    return {captured_.end() - static_cast<std::ptrdiff_t>(std::min(n, captured_.size())), captured_.end()};
  }
  std::size_t captured() {
    std::lock_guard<std::mutex> l(mutex_);
    return captured_.size();
  }
  std::uint64_t forwarded_to_trainee() const { return to_trainee_.load(); }

 private:
  void run() {
    std::vector<std::uint8_t> buf(2048);
    while (!stop_) {
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n = ::recvfrom(fd_, buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n < 0) continue;
      if (from.sin_port == mentor_.sin_port) {
        send_to_trainee(buf.data(), static_cast<std::size_t>(n));
        to_trainee_.fetch_add(1);
        std::lock_guard<std::mutex> l(mutex_);
        captured_.emplace_back(buf.begin(), buf.begin() + n);
      } else if (from.sin_port == trainee_.sin_port) {
        ::sendto(fd_, buf.data(), static_cast<std::size_t>(n), 0, reinterpret_cast<const sockaddr*>(&mentor_),
                 sizeof mentor_);
      }
    }
  }

  int fd_;
  sockaddr_in mentor_, trainee_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> to_trainee_{0};
  std::mutex mutex_;
  std::vector<std::vector<std::uint8_t>> captured_;
  std::thread thread_;
};

std::vector<std::string> site_args(const char* cfg, std::uint16_t local, std::uint16_t relay,
                                   const std::filesystem::path& dir, const std::string& who) {
  return {"--config", source(cfg).string(), "--local", "127.0.0.1:" + std::to_string(local), "--peer",
          "127.0.0.1:" + std::to_string(relay), "--key-file", (dir / "session.key").string(), "--set",
          "network.session_id=" + std::to_string(kSessionId), "--set", "network.key_id=" + std::to_string(kKeyId),
          "--netem", "delay 20ms 2ms", "--predictor", "none", "--set", "jitter_buffer.mode=preset", "--set",
          "jitter_buffer.preset_max_delay_ms=40", "--set", "network.ve_listen=\"\"", "--position-log",
          (dir / (who + ".csv")).string(), "--stats-json", (dir / (who + ".json")).string()};
}

struct FloodPlan {
  std::uint64_t random = 0, forged = 0, wrong_session = 0, unknown_key = 0, replay_recent = 0, replay_old = 0;
  [[nodiscard]] std::uint64_t total() const {
    return random + forged + wrong_session + unknown_key + replay_recent + replay_old;
  }
};

TEST(Flood, TenToTheFiveRandomForgedAndReplayedDatagramsAreDroppedAndCountedByReason) {
  const auto dir = temp_dir("telementor-flood");
  (void)make_key(dir);
  const std::uint16_t pm = free_udp_port(), pt = free_udp_port(), pr = free_udp_port();
  ASSERT_TRUE(pm != pt && pt != pr && pm != pr);
  Relay relay(pr, pm, pt);
  const auto hrtc = binary("hrtc/hrtc");
  Process trainee(hrtc, site_args("configs/trainee.yaml", pt, pr, dir, "trainee"), dir / "trainee.out");
  Process mentor(hrtc, site_args("configs/mentor.yaml", pm, pr, dir, "mentor"), dir / "mentor.out");

  // Let the session come up and build a history worth replaying (> 3 s of mentor datagrams).
  const auto ready_by = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (relay.captured() <= 3000u && std::chrono::steady_clock::now() < ready_by)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_FALSE(mentor.wait(std::chrono::milliseconds(0))) << mentor.output();
  ASSERT_FALSE(trainee.wait(std::chrono::milliseconds(0))) << trainee.output();
  ASSERT_GT(relay.captured(), 3000u) << "the mentor sent too little to replay; trainee:\n" << trainee.output();
  // The first 2000 of these are more than a replay window (1024) behind by the time they are replayed.
  const std::vector<std::vector<std::uint8_t>> history = relay.latest(relay.captured());
  const std::uint64_t top_seq = be64(history.back().data() + 12);

  // 10^5 datagrams from the relay's (the expected) address, interleaved, paced at ~12.5k/s.
  FloodPlan plan;
  std::mt19937_64 rng(20261213);
  const double flood_from_s = monotonic_s();
  constexpr int kFlood = 100'000;
  std::uint8_t d[200];
  std::vector<std::vector<std::uint8_t>> recent;
  for (int i = 0; i < kFlood; ++i) {
    // 30% random bytes, 36% forged, 2% + 2% other session / unknown key, 14% + 16% replays.
    const int kind = i % 50;
    if (i % 100 == 0) recent = relay.latest(300);
    std::size_t n = 0;
    if (kind < 15) {
      n = rng() % 120;
      for (std::size_t k = 0; k < n; ++k) d[k] = static_cast<std::uint8_t>(rng());
      ++plan.random;
    } else if (kind < 35) {
      // Well-formed header from "the mentor", fresh sequence number, random payload and tag.
      n = 52 + rng() % 100;
      for (std::size_t k = 0; k < n; ++k) d[k] = static_cast<std::uint8_t>(rng());
      d[0] = 'T', d[1] = 'M', d[2] = telementor::security::kWireVersion, d[3] = 1;
      const std::uint32_t session = kind == 33 ? kSessionId ^ 0x100u : kSessionId;
      const std::uint32_t key = kind == 34 ? 7u : kKeyId;
      put_be32(d + 4, session);
      put_be32(d + 8, key);
      put_be64(d + 12, top_seq + 1'000'000 + static_cast<std::uint64_t>(i));
      if (kind == 33) ++plan.wrong_session;
      else if (kind == 34) ++plan.unknown_key;
      else ++plan.forged;
    }
    if (kind < 35) {
      relay.send_to_trainee(d, n);
    } else {
      // Replays: recent ones (< 300 datagrams behind the newest, well inside the 1024 window)
      // and ones from the first seconds of the session (far below it).
      if (kind < 42) {
        const auto& g = recent[rng() % recent.size()];
        relay.send_to_trainee(g.data(), g.size());
        ++plan.replay_recent;
      } else {
        const auto& g = history[rng() % 2000];
        relay.send_to_trainee(g.data(), g.size());
        ++plan.replay_old;
      }
    }
    if (i % 100 == 99) std::this_thread::sleep_for(std::chrono::milliseconds(8));
  }
  // And strangers: genuine datagrams from another port. The hrtc's socket is connected to its
  // peer, so the kernel discards these before the hrtc could see (or count) them.
  constexpr int kForeign = 1000;
  {
    const int stranger = bound_udp_socket(0);
    const sockaddr_in to = loopback(pt);
    for (int i = 0; i < kForeign; ++i) {
      const auto& g = history[static_cast<std::size_t>(i)];
      ::sendto(stranger, g.data(), g.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    }
    ::close(stranger);
  }
  const double flood_to_s = monotonic_s();
  RecordProperty("flood_s", std::to_string(flood_to_s - flood_from_s));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));

  ASSERT_EQ(stop_both_cleanly(mentor, trainee), "");
  const std::uint64_t genuine = relay.forwarded_to_trainee();

  // The drop counters account for the flood, by reason.
  const nlohmann::json jt = read_stats(dir / "trainee.json");
  const nlohmann::json& sec = jt["link"]["detail"]["security"];
  const nlohmann::json& why = sec["dropped_by_reason"];
  auto count = [&](const char* reason) { return why[reason].get<std::uint64_t>(); };
  const std::uint64_t accepted = sec["accepted"].get<std::uint64_t>();
  std::cout << "flood: sent " << plan.total() << " (random " << plan.random << ", forged " << plan.forged
            << ", other session " << plan.wrong_session << ", unknown key " << plan.unknown_key << ", replays recent "
            << plan.replay_recent << " / old " << plan.replay_old << ") + " << kForeign << " from a stranger in "
            << flood_to_s - flood_from_s << " s; genuine forwarded " << genuine << "\ntrainee security: " << sec.dump()
            << "\ntrainee udp: " << jt["link"]["detail"]["udp"].dump() << std::endl;
  ASSERT_EQ(plan.total(), static_cast<std::uint64_t>(kFlood));
  // Nothing forged or replayed got through: every accepted datagram is one the mentor sent.
  EXPECT_LE(accepted, genuine);
  EXPECT_GE(accepted, genuine * 99 / 100) << "genuine datagrams were lost in the flood";
  // Every datagram that reached the socket was either accepted or dropped for a reason, and
  // hardly any were lost before it (kernel buffer, receive ring).
  const std::uint64_t auth_seen = accepted + sec["dropped"].get<std::uint64_t>();
  const std::uint64_t sent_to_trainee = genuine + plan.total();
  EXPECT_LE(auth_seen, sent_to_trainee);
  EXPECT_LE(jt["link"]["detail"]["udp"]["received"].get<std::uint64_t>(), sent_to_trainee) << "a stranger got through";
  EXPECT_GE(auth_seen, sent_to_trainee - sent_to_trainee / 200) << "more than 0.5% never reached the authenticator";
  const std::uint64_t slack = plan.total() / 200;
  EXPECT_NEAR(static_cast<double>(count("too_short") + count("bad_header")), static_cast<double>(plan.random), slack);
  EXPECT_NEAR(static_cast<double>(count("bad_mac")), static_cast<double>(plan.forged), slack);
  EXPECT_NEAR(static_cast<double>(count("wrong_session")), static_cast<double>(plan.wrong_session), slack);
  EXPECT_NEAR(static_cast<double>(count("unknown_key")), static_cast<double>(plan.unknown_key), slack);
  EXPECT_NEAR(static_cast<double>(count("replayed") + count("too_old")),
              static_cast<double>(plan.replay_recent + plan.replay_old), slack);
  EXPECT_GE(count("replayed"), plan.replay_recent * 9 / 10);
  EXPECT_GE(count("too_old"), plan.replay_old * 9 / 10);
  EXPECT_EQ(count("unknown_address"), 0u);
  EXPECT_EQ(count("wrong_sender"), 0u);
  for (const char* r : {"too_short", "bad_header", "bad_mac", "wrong_session", "unknown_key", "replayed", "too_old"})
    RecordProperty(r, std::to_string(count(r)));

  // The trainee kept tracking, its link up and its force inside the device limit.
  const double limit_n = jt["device"]["force_limit_n"].get<double>();
  EXPECT_LE(jt["device"]["max_sent_n"].get<double>(), limit_n);
  const std::vector<std::string_view> cols = {"t", "fx", "fy", "fz", "status"};
  const auto log = telementor::predictor::read_csv_columns(dir / "trainee.csv", cols);
  std::size_t during = 0, up = 0;
  double max_force = 0.0;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    const double f = std::sqrt(log.columns[1][i] * log.columns[1][i] + log.columns[2][i] * log.columns[2][i] +
                               log.columns[3][i] * log.columns[3][i]);
    max_force = std::max(max_force, f);
    if (log.columns[0][i] >= flood_from_s && log.columns[0][i] <= flood_to_s) {
      ++during;
      if (log.columns[4][i] == 2.0) ++up;
    }
  }
  EXPECT_LE(max_force, limit_n + 1e-5);  // the log has 6 decimals
  ASSERT_GT(during, 1000u);
  // The trainee's link kept up during the flood. Not 100%: on a shared, loaded 2-core machine
  // (with ctest -j2, next to another pair of hrtcs) both links go down for moments flood or
  // not (the relay is a thread of this test, next to the flooding one). The unflooded
  // mentor's link over the same window is the control: the flood must not cost the trainee
  // more than a few percent beyond it. Alone on the machine: 100% up.
  const std::vector<std::string_view> status_col = {"t", "status"};
  const auto mlog = telementor::predictor::read_csv_columns(dir / "mentor.csv", status_col);
  std::size_t m_during = 0, m_up = 0;
  for (std::size_t i = 0; i < mlog.rows(); ++i)
    if (mlog.columns[0][i] >= flood_from_s && mlog.columns[0][i] <= flood_to_s) {
      ++m_during;
      if (mlog.columns[1][i] == 2.0) ++m_up;
    }
  ASSERT_GT(m_during, 1000u);
  const double up_share = static_cast<double>(up) / static_cast<double>(during);
  const double control = static_cast<double>(m_up) / static_cast<double>(m_during);
  std::cout << "link up during the flood: trainee " << up_share << ", mentor (control) " << control << std::endl;
  EXPECT_TRUE(up_share >= 0.97 || up_share >= control - 0.05)
      << "trainee up " << up_share << " of the flood, the mentor " << control << "; trainee link: "
      << jt["link"]["detail"]["state_changes"] << " state changes";
  RecordProperty("up_during_flood", std::to_string(up_share));
  RecordProperty("mentor_up_during_flood", std::to_string(control));
  const auto track_m = telementor::predictor::read_position_csv(dir / "mentor.csv");
  const auto track_t = telementor::predictor::read_position_csv(dir / "trainee.csv");
  const telementor::hrtc::TrackingResult r = telementor::hrtc::tracking_rmse(track_m, track_t, 2.0);
  RecordProperty("rmse_sum_mm", std::to_string(r.rmse_mm.sum()));
  // Tracking says something only if the machine let the link work: with the control link down
  // for more than 5% of the flood (seen: 43% at load ~13 under ctest -j2), it is not judged.
  if (control >= 0.95) {
    for (int axis = 0; axis < 3; ++axis) EXPECT_LT(r.rmse_mm[axis], 10.0) << "axis " << axis;
  } else {
    std::cout << "tracking not judged: the mentor's link was up only " << control << " of the flood" << std::endl;
  }
}

}  // namespace
