// A peer's clock stepped by 1 s: clock sync must see a step (not drift) and re-converge in
// well under a second, and never see one in ordinary jitter. (End to end, with real
// processes: tests/integration/clock_step_test.cpp.)
#include "telementor/error.hpp"
#include "telementor/link/clock_sync.hpp"

#include <gtest/gtest.h>

#include <map>
#include <random>

namespace telementor::link {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;
using std::chrono::seconds;

struct StepRun {
  core::Nanos recovered_after{core::Nanos::max()};  // from the step until |error| stayed < 1 ms
  std::uint64_t steps = 0;
};

// Exchanges over 20 ± jitter ms each way for `duration`; the remote clock is `offset`
// ahead, and `step` more from `step_at` on (step 0: no step).
StepRun run(const ClockSyncConfig& config, core::Nanos jitter, core::Nanos offset, core::Nanos step, core::Nanos step_at, core::Nanos duration,
            std::uint64_t seed) {
  ClockSync sync(config);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::int64_t> delay((milliseconds(20) - jitter).count(),
                                                    (milliseconds(20) + jitter).count());
  std::multimap<core::Nanos, SyncReplyMessage> in_flight;
  StepRun r;
  core::Nanos ok_since = core::Nanos::max();
  for (core::Nanos now{0}; now <= duration; now += microseconds(500)) {
    while (!in_flight.empty() && in_flight.begin()->first <= now) {
      sync.on_reply(in_flight.begin()->second, in_flight.begin()->first);
      in_flight.erase(in_flight.begin());
    }
    const auto remote = [&](core::Nanos local) { return local + offset + (local >= step_at ? step : core::Nanos{0}); };
    if (auto request = sync.poll(now)) {
      const core::Nanos arrive = now + core::Nanos{delay(rng)};
      in_flight.emplace(arrive + core::Nanos{delay(rng)},
                        ClockSync::make_reply(*request, remote(arrive), remote(arrive) + microseconds(50)));
    }
    if (now < step_at) continue;
    const core::Nanos error = sync.offset() - (offset + step);
    const bool ok = sync.valid() && error < milliseconds(1) && error > -milliseconds(1);
    if (ok && ok_since == core::Nanos::max()) ok_since = now;
    if (!ok) ok_since = core::Nanos::max();
  }
  r.recovered_after = ok_since == core::Nanos::max() ? core::Nanos::max() : ok_since - step_at;
  r.steps = sync.steps();
  return r;
}

TEST(ClockSyncStep, A1sStepIsDetectedAndFollowedWithinHalfASecond) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    for (const core::Nanos step : {seconds(1), -seconds(1)}) {
      const StepRun r = run(ClockSyncConfig{}, milliseconds(2), seconds(3), step, seconds(8), seconds(12), seed);
      EXPECT_EQ(r.steps, 1u) << "seed " << seed;
      EXPECT_LE(r.recovered_after, milliseconds(500)) << "seed " << seed << ", step " << step.count();
    }
  }
}

TEST(ClockSyncStep, WithoutDetectionTheMinimumFilterTakesTheWholeWindow) {
  ClockSyncConfig c;
  c.step_confirm = 0;
  const StepRun r = run(c, milliseconds(2), seconds(3), seconds(1), seconds(8), seconds(20), 1);
  EXPECT_EQ(r.steps, 0u);
  EXPECT_GT(r.recovered_after, seconds(3));  // most of the window (128 × 50 ms) must turn over first
}

TEST(ClockSyncStep, OrdinaryJitterIsNeverAStep) {
  // 20 ± 19 ms each way: single samples are off by up to ±19 ms, far below the 100 ms threshold.
  for (std::uint64_t seed = 1; seed <= 50; ++seed) {
    const StepRun r = run(ClockSyncConfig{}, milliseconds(19), seconds(3), core::Nanos{0}, seconds(100), seconds(10), seed);
    EXPECT_EQ(r.steps, 0u) << "seed " << seed;
  }
}

TEST(ClockSyncStep, BadStepConfigIsRefused) {
  ClockSyncConfig c;
  c.step_confirm = 17;
  EXPECT_THROW(ClockSync{c}, telementor::InvalidArgument);
  c.step_confirm = 3;
  c.step_threshold = core::Nanos{0};
  EXPECT_THROW(ClockSync{c}, telementor::InvalidArgument);
}

}  // namespace
}  // namespace telementor::link

namespace telementor::link {
namespace {

TEST(ClockSyncStep, SlowExchangesAreNoEvidenceOfAStep) {
  // The responder stalls 400 ms on its way back for five exchanges in a row: those offsets
  // are 200 ms off, but their rtt shows why, so no step is declared and the estimate holds.
  ClockSync sync{ClockSyncConfig{}};
  core::Nanos now{0};
  const core::Nanos offset = std::chrono::seconds(3);
  for (int i = 0; i < 200; ++i) {
    const auto req = sync.poll(now);
    if (req) {
      const core::Nanos stall = i >= 150 && i < 155 ? std::chrono::milliseconds(400) : core::Nanos{0};
      const core::Nanos t2 = now + std::chrono::milliseconds(20) + offset;
      sync.on_reply(ClockSync::make_reply(*req, t2, t2 + std::chrono::microseconds(50)),
                    now + std::chrono::milliseconds(40) + stall);
    }
    now += std::chrono::milliseconds(50);
  }
  EXPECT_EQ(sync.steps(), 0u);
  EXPECT_LT(sync.offset() - offset, core::Nanos{std::chrono::milliseconds(1)});
  EXPECT_GT(sync.offset() - offset, -core::Nanos{std::chrono::milliseconds(1)});
}

}  // namespace
}  // namespace telementor::link
