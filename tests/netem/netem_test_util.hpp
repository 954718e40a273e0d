#pragma once
// Shared helpers for the netem tests: sinks that stand in for the wire and a driver that
// sends datagrams at a fixed period in simulated time.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/core/transport.hpp"
#include "telementor/netem/netem.hpp"

namespace netem_test {

using telementor::core::Nanos;

/// A wire that accepts everything (or fails every `fail_every`-th datagram) and remembers
/// what arrived: the first 8 payload bytes as the sender's sequence number, and the time.
class Sink final : public telementor::core::DatagramTransport {
 public:
  explicit Sink(const telementor::core::Clock& clock, std::size_t reserve = 0, std::uint64_t fail_every = 0)
      : clock_(clock), fail_every_(fail_every) {
    arrivals.reserve(reserve);
  }
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    ++calls_;
    if (fail_every_ != 0 && calls_ % fail_every_ == 0) return telementor::core::TransportErrc::would_block;
    std::uint64_t seq = 0;
    std::memcpy(&seq, payload.data(), std::min(sizeof seq, payload.size()));
    if (arrivals.size() < arrivals.capacity()) arrivals.push_back({seq, clock_.now()});
    return {};
  }
  std::error_code receive(std::span<std::byte>, telementor::core::DatagramInfo&) noexcept override {
    return telementor::core::TransportErrc::would_block;
  }
  struct Arrival {
    std::uint64_t seq;
    Nanos time;
  };
  std::vector<Arrival> arrivals;

 private:
  const telementor::core::Clock& clock_;
  std::uint64_t fail_every_;
  std::uint64_t calls_ = 0;
};

/// Sends `count` datagrams of `size` bytes (sequence number in the first 8), one every
/// `period`, polling each step; then runs the clock until the queue is empty.
inline void drive(telementor::netem::NetemTransport& netem, telementor::core::SimulatedClock& clock, std::uint64_t count,
                  Nanos period, std::size_t size = 64) {
  std::array<std::byte, telementor::core::kMaxDatagramBytes> buf{};
  for (std::uint64_t i = 0; i < count; ++i) {
    std::memcpy(buf.data(), &i, sizeof i);
    (void)netem.send({buf.data(), size});
    clock.advance(period);
    netem.poll();
  }
  while (netem.queued() > 0) {
    clock.set(std::max(clock.now(), netem.next_event_time()));
    netem.poll();
  }
}

struct MeanSd {
  double mean = 0.0;
  double sd = 0.0;
  std::size_t n = 0;
};

inline MeanSd mean_sd(const std::vector<double>& v) {
  MeanSd m;
  m.n = v.size();
  if (v.empty()) return m;
  double sum = 0.0;
  for (double x : v) sum += x;
  m.mean = sum / static_cast<double>(v.size());
  double sq = 0.0;
  for (double x : v) sq += (x - m.mean) * (x - m.mean);
  m.sd = std::sqrt(sq / static_cast<double>(v.size() > 1 ? v.size() - 1 : 1));
  return m;
}

/// Experienced delays (release - submit, ms) of the delivered records.
inline std::vector<double> delays_ms(std::span<const telementor::netem::PacketRecord> log) {
  std::vector<double> d;
  d.reserve(log.size());
  for (const auto& r : log) {
    if (r.fate == telementor::netem::Fate::delivered) d.push_back(telementor::core::to_seconds(r.release_time - r.submit_time) * 1e3);
  }
  return d;
}

/// Lengths of runs of consecutive lost originals.
inline std::vector<std::size_t> loss_bursts(std::span<const telementor::netem::PacketRecord> log) {
  std::vector<std::size_t> bursts;
  std::size_t run = 0;
  for (const auto& r : log) {
    if (r.copy != 0) continue;
    if (telementor::netem::is_model_loss(r.fate)) {
      ++run;
    } else if (run > 0) {
      bursts.push_back(run);
      run = 0;
    }
  }
  if (run > 0) bursts.push_back(run);
  return bursts;
}

}  // namespace netem_test
