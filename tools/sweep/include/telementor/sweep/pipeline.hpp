#pragma once
// The experiment's haptic path: one sender, one emulated link, one receiving channel whose
// jitter buffer feeds every method's predictor the same played samples and asks each for the
// same instants (the buffer's timing never depends on the predictor). So every method sees
// exactly the same sensor noise, estimator output and emulator decisions — a paired
// comparison, and the same numbers as running each method on its own with the same seed
// (tested), for the cost of one link per (delay, run).
// Used by experiment.cpp; public so tests can look at the raw series.

#include <cstdint>
#include <string>
#include <vector>

#include "telementor/sweep/experiment.hpp"

namespace telementor::sweep {

struct PipelineSetup {
  const Trajectory* trajectory = nullptr;
  const SweepConfig* config = nullptr;
  double delay_ms = 0.0;
  std::vector<MethodSpec> methods;
  std::uint64_t seed = 1;  ///< sensor noise and emulator
};

/// One receiver's playout, indexed by the trajectory sample its frame is for.
struct ReceiverOutput {
  std::vector<Vec3> predicted_mm;  ///< predicted remote position for instant k / rate
  std::vector<Vec3> truth_mm;      ///< the true position at the frame's exact instant
  std::vector<std::uint8_t> have;  ///< 1 where a frame was played for sample k
  std::uint64_t played = 0, concealed = 0, late = 0, lost = 0;
};

struct PipelineOutput {
  std::vector<ReceiverOutput> receivers;  ///< in setup.methods order
  std::uint64_t sent = 0;
  double max_delay_ms = 0.0;  ///< T_d^max
  /// Loopback: the latest any sample left after its tick, ms (0 offline). A platform stall
  /// shows here: the samples due meanwhile leave in a burst, which no offline run has.
  double sender_late_max_ms = 0.0;
  /// Loopback: samples that left more than one period after their tick.
  std::uint64_t sender_bunched = 0;
  /// Loopback: the latest the receiving side woke after it meant to, ms (0 offline). A stall of
  /// the receiver alone plays the slots due meanwhile late, with horizons no offline run has.
  double receiver_late_max_ms = 0.0;
  /// Samples the receiving channel refused (link::ValidationLimits: a path or its estimates
  /// outside the link's plausibility bounds are not played; SweepConfig::max_refused_percent),
  /// and why most of them were, with the bounds.
  std::uint64_t refused = 0;
  std::string refused_why;
};

/// Simulated time: SimulatedClock, a MemoryTransport pair as the wire under each site's
/// link::LinkStack (emulator on its egress, authenticator unless config.authenticate is off).
[[nodiscard]] PipelineOutput run_offline(const PipelineSetup& setup);
/// Real time: the same stacks over sockets on 127.0.0.1, sender on its own thread. Takes
/// the trajectory's duration plus T_d^max of wall time.
[[nodiscard]] PipelineOutput run_loopback(const PipelineSetup& setup);

/// Per-axis metrics of one receiver (see experiment.hpp for the definitions). `turns_truth`
/// is the sampled true trajectory (turning points); `first` the first scored sample.
[[nodiscard]] AxisMetrics score_axis(const std::vector<Vec3>& turns_truth, const ReceiverOutput& rx, std::size_t first,
                                     int axis, double prominence_mm, std::uint64_t* scored = nullptr);

}  // namespace telementor::sweep
