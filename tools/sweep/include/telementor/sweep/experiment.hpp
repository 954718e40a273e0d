#pragma once
// The delay-sweep experiment of §3.6.2 / Fig. 3.14d as a library, so the CLI
// (`telementor sweep`) and the tests run the same thing.
//
// One run = one trajectory through the HRTC's own haptic path, for one delay and one
// receive-side method:
//   truth p(t) ─ sensor (uniform ±noise_mm, seeded) ─ sender estimator (hrtc::make_estimator
//   "imm": the IMM bank of jerk models) ─ link codec ─ the hrtc's link stack
//   (authentication, NetemTransport "delay D [jitter J] [loss L] [extra]" seeded, the
//   wire, link/stack.hpp) ─ decoder ─ JitterBuffer
//   (preset T_d^max = D + J + margin) ─ predictor (the HRTC's link::RemoteStatePredictor,
//   one per method: none / first-order / kf4 / adaptive / auto)
// and the receiver's playout output for instant t is compared with the TRUE position p(t)
// (not the noisy or estimated one). Metrics per axis (Eq. 3.51, never combined):
//   rmse_mm       √(mean (p̂ − p)²) over the played frames after warmup_s;
//   max_error_mm  max |p̂ − p| over the same frames;
//   overshoot_mm  at each turning point of the true trajectory on that axis (a sign change
//                 of its velocity whose extreme stands at least turn_prominence_mm above the
//                 neighbouring turning points), how far the prediction goes past the true
//                 extreme — for a maximum p*: max(0, max p̂ − p*), for a minimum
//                 max(0, p* − min p̂), p̂ taken over the window from the midpoint to the
//                 previous turning point to the midpoint to the next one — and the largest
//                 such value over the run (0 when the axis has no turning point).
// Modes: offline — simulated time (SimulatedClock, MemoryTransport), deterministic and fast;
// loopback — the same pipeline through two AsioUdpTransports on 127.0.0.1 in real time
// (sender and receiver on their own threads, the emulator on the sender's egress).
//
// Setup-time code: allocates and throws (std::invalid_argument for bad input).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"
#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::sweep {

using predictor::Vec3;

/// A true trajectory sampled uniformly at the servo rate (mm, s from 0).
struct Trajectory {
  std::string name;  ///< preset name or file path
  double rate_hz = 1000.0;
  std::vector<Vec3> position_mm;  ///< sample k at k / rate_hz
  [[nodiscard]] double duration_s() const noexcept {
    return position_mm.empty() ? 0.0 : static_cast<double>(position_mm.size() - 1) / rate_hz;
  }
  /// Linear interpolation at t_s (clamped to the ends); for the real-time loopback.
  [[nodiscard]] Vec3 at(double t_s) const noexcept;
};

/// Preset names: "hand3d", "drawing" (predictor/presets.hpp) and "handwriting" (hrtc's
/// letters script).
[[nodiscard]] std::vector<std::string> trajectory_preset_names();

/// A preset name, or a t,x,y,z CSV file (resampled to rate_hz with a natural cubic spline).
/// duration_s > 0 cuts the trajectory (presets are generated that long; files are cut, never
/// extended); 0 = the preset's default 20 s or the whole file. Throws std::invalid_argument
/// (unknown preset) or telementor::CsvError (bad file: file, line, column).
[[nodiscard]] Trajectory load_trajectory(const std::string& spec, double rate_hz, double duration_s = 0.0);

enum class Mode : std::uint8_t { offline, loopback };

/// A receive-side method: one of predictor::Method (auto = Method::auto_select).
struct MethodSpec {
  std::string name;  ///< "none", "first-order", "kf4", "adaptive", "auto"
  predictor::Method method = predictor::Method::adaptive;
};
/// Parses a method name; std::invalid_argument listing the known names otherwise.
[[nodiscard]] MethodSpec parse_method_spec(const std::string& name);

struct SweepConfig {
  std::vector<double> delays_ms{10, 20, 30, 40, 50, 60, 70, 80, 90, 100};
  double jitter_ms = 0.0;      ///< netem uniform jitter half-width
  double loss_percent = 0.0;   ///< netem "loss random"
  std::string netem_extra;     ///< more tc-netem options appended to "delay D J loss L"
  std::vector<std::string> methods{"none", "first-order", "kf4", "adaptive", "auto"};
  int runs = 5;
  std::uint64_t seed = 1;      ///< run r uses seed + r for the sensor noise and the emulator
  Mode mode = Mode::offline;
  double sample_rate_hz = 1000.0;  ///< servo and send rate
  double noise_mm = 0.03;      ///< sensor: uniform ±noise_mm per axis (thesis §3.6.1)
  double margin_ms = 1.0;      ///< T_d^max = D + J + margin (rounded up to T_s)
  double warmup_s = 0.25;      ///< played frames before this (sender time) are not scored
  double turn_prominence_mm = 2.0;
  int threads = 0;             ///< offline worker threads; 0 = hardware concurrency (≤ 2 used well here)
  /// Authenticate every datagram as the hrtc does (link/stack.hpp, a key made per run). Off
  /// only to measure the link without it: in simulated time it changes no figure unless the
  /// profile has a rate limit (the MAC makes datagrams 52 bytes longer) or corruption
  /// (caught by the MAC instead of the codec's CRC) or duplicates (replays to the MAC).
  bool authenticate = true;
  /// Loopback: a run whose sender or receiver woke more than max_late_ms after it meant to (a
  /// platform stall: the samples due meanwhile leave in a burst, the slots due meanwhile play
  /// late, which no network does and no offline run has) is not kept but run again, up to
  /// `attempts` runs in all; when every one stalls the sweep fails (RunError) naming the point,
  /// rather than report a figure that measures the host. 0: keep every run as it came. The
  /// default is about twice the worst of 24 runs on an idle 2-core host (11.2 ms).
  double max_late_ms = 20.0;
  int attempts = 4;
  /// The share of the samples sent that the receiving link may refuse (its plausibility bounds,
  /// link::ValidationLimits), %, in [0, 100]. A refused sample is never played and the receiver
  /// conceals it as a lost one: a real recording's glitch (fmhash_01: 18 of 8187, an
  /// acceleration estimate past 1e6 mm/s²) is the link's behaviour and is reported
  /// (RunResult::refused, summary.json's link.refused). A path that leaves the workspace loses
  /// whole strokes (a generated one: 1231 of 2813), and scored over the rest its figures
  /// describe concealment, not prediction: past this share the sweep fails (RunError).
  double max_refused_percent = 1.0;
  /// method overridden per run; auto's settings are predictor.auto_select.
  predictor::RemotePredictorConfig predictor;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// The netem profile text for one delay (what NetemConfig::parse gets).
[[nodiscard]] std::string netem_profile(const SweepConfig& config, double delay_ms);

struct AxisMetrics {
  double rmse_mm = 0.0;
  double max_error_mm = 0.0;
  double overshoot_mm = 0.0;
};

/// One (delay, method, run): per-axis metrics and what the link did.
struct RunResult {
  double delay_ms = 0.0;
  std::string method;
  int run = 0;
  std::array<AxisMetrics, 3> axes{};
  std::uint64_t frames_scored = 0;
  std::uint64_t sent = 0, played = 0, concealed = 0, late = 0, lost = 0;
  std::uint64_t refused = 0;  ///< samples the receiving link refused (PipelineOutput::refused)
  double max_delay_ms = 0.0;  ///< T_d^max used
  double sender_late_max_ms = 0.0;  ///< loopback: PipelineOutput::sender_late_max_ms
  std::uint64_t sender_bunched = 0;  ///< loopback: PipelineOutput::sender_bunched
  double receiver_late_max_ms = 0.0;  ///< loopback: PipelineOutput::receiver_late_max_ms
  int attempts = 1;  ///< loopback: runs it took to get one no later than SweepConfig::max_late_ms
};

/// One run. Throws std::invalid_argument for a bad netem profile or config.
[[nodiscard]] RunResult run_once(const Trajectory& trajectory, const SweepConfig& config, double delay_ms,
                                 const MethodSpec& method, int run);

/// Mean and sample standard deviation over runs.
struct Stat {
  double mean = 0.0;
  double std = 0.0;
};

struct SweepResult {
  SweepConfig config;
  std::string trajectory;
  double trajectory_duration_s = 0.0;
  std::vector<RunResult> runs;  ///< ordered delay, method (config order), run
  /// Mean/std of rmse (or max error / overshoot: field 0/1/2) for (delay index, method, axis).
  [[nodiscard]] Stat stat(std::size_t delay_index, const std::string& method, int axis, int field = 0) const;
  /// Per delay: the method with the lowest mean RMSE on that axis.
  [[nodiscard]] std::vector<std::string> best_by_delay(int axis, bool include_auto = false) const;
};

/// Progress: done and total runs.
using Progress = std::function<void(std::size_t done, std::size_t total)>;

/// Every delay × method × run (offline: in parallel over config.threads; loopback: one after
/// another, in real time).
[[nodiscard]] SweepResult run_sweep(const Trajectory& trajectory, const SweepConfig& config,
                                    const Progress& progress = {});

/// A delay where the best fixed method on an axis changes between adjacent grid points,
/// interpolated linearly where the two methods' mean RMSE curves cross.
struct Crossover {
  int axis = 0;
  std::string from, to;
  double delay_ms = 0.0;
};
[[nodiscard]] std::vector<Crossover> crossovers(const SweepResult& result, bool include_auto = false);

/// Loopback: how late the host ran the sweep's real-time threads, over the kept runs (one
/// sender and one receiving side per run), and how many runs were repeated for a stall.
struct HostTiming {
  double sender_late_max_ms = 0.0;
  double receiver_late_max_ms = 0.0;
  std::uint64_t sender_bunched_max = 0;
  std::uint64_t runs = 0;
  std::uint64_t runs_repeated = 0;
};
[[nodiscard]] HostTiming host_timing(const SweepResult& result);
/// HostTiming as JSON with the limit it was held to (`host_timing` in result_json, loopback only).
[[nodiscard]] nlohmann::json host_timing_json(const SweepResult& result);

/// sweep.csv: delay_ms,method,axis,run,rmse_mm,max_error_mm,overshoot_mm (one row per
/// delay × method × axis × run). Throws telementor::CsvError / std::runtime_error on I/O errors.
void write_sweep_csv(const std::filesystem::path& path, const SweepResult& result);
/// The --json document: {"delays_ms":[..],"methods":{m:{"rmse_mm":{"x":[..],..},"rmse_std_mm":..}},
/// "crossovers_ms":{"x":[{"from":..,"to":..,"delay_ms":..}],..}}, and for a loopback sweep
/// "host_timing" (host_timing_json).
[[nodiscard]] nlohmann::json result_json(const SweepResult& result);
/// summary.json: result_json plus the configuration, max error, overshoot, link counters,
/// and auto's ratio to the best fixed method per delay and axis.
[[nodiscard]] nlohmann::json summary_json(const SweepResult& result);
/// auto's mean RMSE over the best fixed method's, per delay and axis (empty without auto or
/// without a fixed method); the worst over all is max of them.
[[nodiscard]] std::vector<std::array<double, 3>> auto_ratios(const SweepResult& result);

}  // namespace telementor::sweep
