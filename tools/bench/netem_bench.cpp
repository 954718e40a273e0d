// NetemTransport cost per datagram: one send() (which polls before and after) plus one
// poll() per simulated millisecond, at the queue depth the profile settles to.
//   build/dev/tools/netem_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <array>
#include <cstring>

#include "telementor/core/clock.hpp"
#include "telementor/netem/netem.hpp"

namespace {

// The wire: accepts and forgets (the emulator's own cost is what is measured).
class NullTransport final : public telementor::core::DatagramTransport {
 public:
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    bytes_ += payload.size();
    return {};
  }
  std::error_code receive(std::span<std::byte>, telementor::core::DatagramInfo&) noexcept override {
    return telementor::core::TransportErrc::would_block;
  }
  std::uint64_t bytes_ = 0;
};

void run(benchmark::State& state, const char* profile, telementor::core::Nanos period) {
  telementor::core::SimulatedClock clock;
  NullTransport wire;
  telementor::netem::NetemTransport netem(wire, telementor::netem::NetemConfig::parse(profile), 1, clock, 65536);
  std::array<std::byte, 128> payload{};
  std::uint64_t seq = 0;
  for (auto _ : state) {
    std::memcpy(payload.data(), &seq, sizeof seq);
    ++seq;
    benchmark::DoNotOptimize(netem.send(payload));
    clock.advance(period);
    netem.poll();
  }
  state.counters["queue_depth"] = static_cast<double>(netem.queued());
  state.counters["delivered"] = static_cast<double>(netem.tally().delivered);
  benchmark::DoNotOptimize(wire.bytes_);
}

using namespace std::chrono_literals;

void BM_NetemPassThrough(benchmark::State& s) { run(s, "", 1ms); }
void BM_NetemDelay20msNormal(benchmark::State& s) { run(s, "delay 20ms 5ms distribution normal loss 1%", 1ms); }
void BM_NetemFullProfile(benchmark::State& s) {
  run(s, "delay 50ms 10ms 25% distribution paretonormal loss gemodel 1% 30% duplicate 1% corrupt 0.1% "
         "reorder 1% gap 5 rate 100mbit", 1ms);
}
// 1 s of delay at 10 kHz: about 10000 datagrams held, the heap's deep end.
void BM_NetemDeepQueue(benchmark::State& s) { run(s, "delay 1s 100ms", 100us); }

}  // namespace

BENCHMARK(BM_NetemPassThrough);
BENCHMARK(BM_NetemDelay20msNormal);
BENCHMARK(BM_NetemFullProfile);
BENCHMARK(BM_NetemDeepQueue);
BENCHMARK_MAIN();
