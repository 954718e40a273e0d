// link_bench: the haptic link stack's own latency overhead on loopback, beside a bare Asio
// UDP exchange measured in the same run.
//
//   bare   a blocking Asio UDP socket pair: sender stamps steady_clock into the payload, a
//          receiver thread blocked in receive_from takes now - stamp (one way), and echoes;
//          the sender also takes the round trip.
//   stack  servo push -> spsc queue -> channel thread -> codec -> NetemTransport (zero delay)
//          -> AsioUdpTransport -> I/O thread ring -> channel thread -> decode/validate ->
//          jitter buffer (playout-ready: in the buffer, waiting for its due time):
//          now - push time, taken on the receiving channel thread right after on_sample.
// Both send at the servo rate (1 kHz) so threads wake from sleep as they do in service.
// Prints medians and p99 (µs) and the stack-minus-bare differences. Target: p99 overhead
// under 100 µs.
//
//   link_bench [samples=5000] [rt_priority=0] [spin_us=0]
#include <utility>  // before Asio (Boost 1.74 + GCC 12)

#include <algorithm>
#include <boost/asio.hpp>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <atomic>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "telementor/hrtc/asio_udp_transport.hpp"
#include "telementor/hrtc/haptic_link.hpp"
#include "telementor/hrtc/thread_priority.hpp"
#include "telementor/netem/netem.hpp"

namespace {

using namespace telementor;
namespace lk = telementor::link;
namespace asio = boost::asio;
using asio::ip::udp;
using std::chrono::microseconds;
using std::chrono::milliseconds;

struct Figures {
  double median_us = 0, p99_us = 0, max_us = 0;
  std::size_t n = 0;
};

Figures figures(std::vector<Nanos> v) {
  Figures f;
  if (v.empty()) return f;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    return static_cast<double>(v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))].count()) * 1e-3;
  };
  f.median_us = at(0.5);
  f.p99_us = at(0.99);
  f.max_us = static_cast<double>(v.back().count()) * 1e-3;
  f.n = v.size();
  return f;
}

void print(const char* name, const Figures& f) {
  std::printf("%-34s n=%5zu  median %8.1f us  p99 %8.1f us  max %9.1f us\n", name, f.n, f.median_us, f.p99_us,
              f.max_us);
}

Nanos steady_now() { return std::chrono::steady_clock::now().time_since_epoch(); }

// Bare Asio: one-way (receiver thread) and round trip (sender), 1 kHz.
void bare(int samples, int priority, std::vector<Nanos>& one_way, std::vector<Nanos>& rtt) {
  asio::io_context io;
  udp::socket a(io, udp::endpoint(asio::ip::address_v4::loopback(), 0));
  udp::socket b(io, udp::endpoint(asio::ip::address_v4::loopback(), 0));
  const udp::endpoint a_ep = a.local_endpoint(), b_ep = b.local_endpoint();
  std::vector<Nanos> received;
  received.reserve(static_cast<std::size_t>(samples));
  std::thread echo([&] {
    std::array<std::byte, 256> buf{};
    udp::endpoint from;
    for (int i = 0; i < samples; ++i) {
      const std::size_t n = b.receive_from(asio::buffer(buf), from);
      const Nanos now = steady_now();
      std::int64_t stamp = 0;
      std::memcpy(&stamp, buf.data(), sizeof stamp);
      received.push_back(now - Nanos{stamp});
      b.send_to(asio::buffer(buf.data(), n), a_ep);
    }
  });
  (void)lk::set_realtime_priority(echo, priority);
  std::array<std::byte, 200> msg{};  // about a haptic sample's size
  std::array<std::byte, 256> back{};
  Nanos next = steady_now();
  for (int i = 0; i < samples; ++i) {
    next += milliseconds(1);
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(next));
    const Nanos t0 = steady_now();
    const std::int64_t stamp = t0.count();
    std::memcpy(msg.data(), &stamp, sizeof stamp);
    a.send_to(asio::buffer(msg), b_ep);
    udp::endpoint from;
    (void)a.receive_from(asio::buffer(back), from);
    rtt.push_back(steady_now() - t0);
  }
  echo.join();
  one_way = std::move(received);
}

// The stack: push -> playout-ready on the other site.
struct Watch final : lk::PlayoutSink {
  std::vector<Nanos> latency, to_socket, in_channel;
  std::atomic<bool> measuring{false};
  void on_frame(const lk::PlayoutFrame&) noexcept override {}
  void on_sample_received(const lk::SampleMessage& s, Nanos rx_time) noexcept override {
    // send_time is the push time (the servo's timestamp, same clock).
    if (measuring.load(std::memory_order_acquire) && latency.size() < latency.capacity()) {
      const Nanos now = steady_now();
      latency.push_back(now - s.send_time);
      to_socket.push_back(rx_time - s.send_time);
      in_channel.push_back(now - rx_time);
    }
  }
};

void stack(int samples, int priority, Nanos spin, std::vector<Nanos>& out, std::vector<Nanos>& to_socket,
           std::vector<Nanos>& in_channel) {
  SteadyClock clock;
  lk::AsioUdpConfig tu{{0x7f000001, 0}, std::nullopt};
  tu.realtime_priority = priority;
  lk::AsioUdpTransport udp_trainee(tu, clock);
  lk::AsioUdpConfig mu = tu;
  mu.peer = udp_trainee.local_endpoint();
  lk::AsioUdpTransport udp_mentor(mu, clock);
  netem::NetemTransport mentor_out(udp_mentor, netem::NetemConfig::parse(""), 1, clock);
  netem::NetemTransport trainee_out(udp_trainee, netem::NetemConfig::parse(""), 2, clock);
  lk::HapticLinkConfig cfg;
  cfg.channel.jitter.mode = lk::DelayBudgetMode::preset;
  cfg.channel.jitter.preset_max_delay = milliseconds(5);
  cfg.predictor.method = predictor::Method::kf4;
  cfg.realtime_priority = priority;
  cfg.spin_before_sleep = spin;
  lk::HapticLinkConfig tcfg = cfg;
  cfg.channel.role = lk::Role::mentor;
  tcfg.channel.role = lk::Role::trainee;
  Watch watch;
  watch.latency.reserve(static_cast<std::size_t>(samples) + 16);
  watch.to_socket.reserve(static_cast<std::size_t>(samples) + 16);
  watch.in_channel.reserve(static_cast<std::size_t>(samples) + 16);
  lk::HapticLink mentor(mentor_out, clock, cfg, &udp_mentor.doorbell());
  lk::HapticLink trainee(trainee_out, clock, tcfg, &udp_trainee.doorbell(), nullptr, &watch);
  for (const std::string& note : {udp_trainee.priority_note(), udp_mentor.priority_note(), mentor.start(), trainee.start()}) {
    if (!note.empty()) std::printf("real-time priority refused: %s\n", note.c_str());
  }
  // Wait for the handshake (hello + clock sync) before measuring.
  const Nanos give_up = clock.now() + std::chrono::seconds(5);
  while (trainee.remote(clock.now()).status != hrtc::LinkStatus::up && clock.now() < give_up) {
    lk::LocalSample s;
    s.time = clock.now();
    (void)mentor.push(s);
    std::this_thread::sleep_for(milliseconds(1));
  }
  std::this_thread::sleep_for(milliseconds(20));
  watch.measuring.store(true, std::memory_order_release);
  Nanos next = clock.now();
  for (int i = 0; i < samples; ++i) {
    next += milliseconds(1);
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(next));
    lk::LocalSample s;
    s.time = clock.now();
    s.state.position_mm = {static_cast<double>(i % 100), 0, 0};
    (void)mentor.push(s);
  }
  std::this_thread::sleep_for(milliseconds(50));
  watch.measuring.store(false, std::memory_order_release);
  std::printf("channel-thread loop passes: mentor %llu, trainee %llu\n",
              static_cast<unsigned long long>(mentor.loops()), static_cast<unsigned long long>(trainee.loops()));
  mentor.stop();
  trainee.stop();
  out = watch.latency;
  to_socket = watch.to_socket;
  in_channel = watch.in_channel;
}

}  // namespace

int main(int argc, char** argv) {
  const int samples = argc > 1 ? std::max(100, std::atoi(argv[1])) : 5000;
  const int priority = argc > 2 ? std::atoi(argv[2]) : 0;
  const Nanos spin = microseconds(argc > 3 ? std::atoi(argv[3]) : 0);
  std::printf("link_bench: %d samples at 1 kHz on 127.0.0.1, SCHED_FIFO %s, channel-thread spin %lld us\n",
              samples, priority > 0 ? std::to_string(priority).c_str() : "off",
              static_cast<long long>(spin.count() / 1000));
  std::vector<Nanos> bare_one_way, bare_rtt, stack_latency, to_socket, in_channel;
  bare(samples, priority, bare_one_way, bare_rtt);
  stack(samples, priority, spin, stack_latency, to_socket, in_channel);
  const Figures b1 = figures(bare_one_way), br = figures(bare_rtt), s = figures(stack_latency);
  print("bare Asio UDP one-way", b1);
  print("bare Asio UDP round trip", br);
  print("stack push -> playout-ready", s);
  print("  of which push -> receiving socket", figures(to_socket));
  print("  of which socket -> in the buffer", figures(in_channel));
  std::printf("%-34s         median %8.1f us  p99 %8.1f us   (target p99 < 100 us)\n", "stack overhead (stack - bare 1-way)",
              s.median_us - b1.median_us, s.p99_us - b1.p99_us);
  return 0;
}
