#pragma once
// One site's configuration: plain structs with defaults, loaded from configs/*.yaml and
// validated once at start-up. Every key is optional (the default applies); an unknown
// key, a wrong type or an out-of-range value is a ConfigError naming the file, line,
// column and key. Not real-time code.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/core/role.hpp"
#include "telementor/error.hpp"
#include "telementor/hrtc/controller.hpp"
#include "telementor/hrtc/yaml_map.hpp"
#include "telementor/hrtc/device.hpp"
#include "telementor/hrtc/hand.hpp"
#include "telementor/hrtc/passivity.hpp"
#include "telementor/hrtc/servo.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/predictor/remote_predictor.hpp"

namespace telementor::hrtc {


/// network: where this site listens and where its peer is.
struct NetworkConfig {
  std::string local = "127.0.0.1:47001";  ///< UDP bind address of the haptic channel
  std::string peer = "127.0.0.1:47002";   ///< the other site's haptic channel
  /// TCP address this HRTC listens on for its VE station (the HRTC is the server):
  /// a.b.c.d:port, port 0 = any free port (printed at start); "" = no VE channel.
  std::string ve_listen = "127.0.0.1:0";
  double ve_status_rate_hz = 100.0;       ///< status frames per second to the VE station
  double ve_kp_max_n_mm = 1.0;            ///< largest K_p a VE station may set, N/mm
  double ve_kd_max_n_s_mm = 0.02;         ///< largest K_d a VE station may set, N·s/mm
  /// The secret the VE station proves it holds (a key file, mode 0600, made with
  /// `telementor keygen`), resolved against the config file's folder. "" = key_file, the
  /// session key; with neither, the hrtc refuses to open the VE channel.
  std::string ve_token_file = "";
  double ve_handshake_timeout_s = 1.0;    ///< connect to proof of the key, else closed
  double send_rate_hz = 1000.0;           ///< haptic samples per second (≤ servo rate)
  double handshake_timeout_s = 0.5;       ///< hello retry interval
  double clock_sync_interval_s = 1.0;     ///< how often to re-run clock sync
  /// Seal every haptic/clock-sync datagram with a MAC (keyed BLAKE2b) and drop unauthentic ones
  /// (docs/security.md). false = plain datagrams, for trusted test networks only.
  bool authenticate = true;
  /// Who hands the local samples to the socket: the servo thread itself after its tick (the
  /// default: no hand-off, no wake-up) or the channel thread (a hand-off and a wake-up per
  /// sample); link::SendThread, docs/realtime.md.
  link::SendThread send_from = link::SendThread::servo;
  /// The pre-shared session key (`telementor keygen -o FILE`, mode 0600), resolved against the
  /// config file's folder at load time. Required when authenticate is true (checked at start).
  std::string key_file = "";
  std::uint32_t session_id = 1;  ///< shared by both sites; datagrams of other sessions are dropped
  std::uint32_t key_id = 1;      ///< id of the key in key_file (rotation: docs/security.md)
};

/// device: which stylus and its model.
struct DeviceSection {
  enum class Type : std::uint8_t { simulated, replay };
  Type type = Type::simulated;
  SimulatedDeviceConfig simulated{};
  /// Simulated encoders: "omni" (Eq. 3.6 with Table 3.1 quantization), "ideal", "grid".
  std::string sensor = "omni";
  double grid_step_mm = 0.05;  ///< for sensor: grid
  std::string replay_csv = ""; ///< for type: replay, a t,x,y,z file (relative to the config file)
  bool replay_loop = true;
};

/// hand: the simulated person holding the stylus.
struct HandSection {
  enum class Mode : std::uint8_t {
    none,     ///< nobody holds the stylus
    scripted, ///< follows the script stiffly (the mentor)
    passive,  ///< a soft hand at rest that lets itself be guided (a passive trainee)
    active,   ///< its own, slightly wrong version of the script (an active trainee)
  };
  enum class Script : std::uint8_t { letters, via_points, csv };
  Mode mode = Mode::scripted;
  Script script = Script::letters;
  std::string text = "HI";       ///< letters script
  double height_mm = 40.0;       ///< letters script
  double lift_mm = 10.0;         ///< pen lift between strokes
  double speed_mm_s = 80.0;      ///< mean writing speed (letters, via_points)
  std::vector<Vec3> via_points_mm{};  ///< via_points script (≥ 2), looped
  std::string csv = "";          ///< csv script: t,x,y,z (relative to the config file)
  Vec3 centre_mm = Vec3::Zero(); ///< where the script is centred in the device frame
  HandImpedance impedance{};
  // active mode: how the trainee's version differs from the script
  Vec3 offset_mm{3.0, -2.0, 0.0};
  double scale = 1.1;
  double lag_s = 0.15;
};

/// predictor: the receive-side prediction of the remote device.
struct PredictorSection {
  predictor::RemotePredictorConfig config{};
  /// Band limit of the delay compensation inside the telementoring loop, Hz (0 = off):
  /// see link::BandLimitedPredictor. 1.5 Hz keeps the default devices' loop gain below 0.8.
  double bandwidth_hz = 1.5;
  /// On horizons past bandwidth_cycles / bandwidth_hz (167 ms) the cutoff falls as
  /// bandwidth_cycles / horizon: 1.0 Hz at 250 ms, where 1.5 Hz let the loop ring at
  /// 6-8 Hz (docs/telementoring.md). 0 = bandwidth_hz at every delay.
  double bandwidth_cycles = 0.25;
};

/// jitter_buffer: playout of remote samples (Appendix C.4).
struct JitterBufferSection {
  bool measured = true;              ///< mode: measured (quantile of delays) or preset
  double preset_max_delay_ms = 100.0;  ///< T_d^max in preset mode / start value in measured
  double percentile = 0.99;
  double margin_ms = 3.0;
  double hysteresis_ms = 5.0;
  int window = 2000;
  int min_samples = 200;
  double update_interval_ms = 250.0;
  double min_max_delay_ms = 1.0;
  double max_max_delay_ms = 1000.0;
  int max_missing_steps = 50;        ///< M (Case II)
  int capacity = 4096;
};

/// emulator: network impairment added in-process on this site's egress.
struct EmulatorSection {
  std::string netem = "";    ///< tc-netem syntax, e.g. "delay 50ms 10ms loss 2%"; "" = none
  std::string profile = "";  ///< or a configs/netem/<profile>.yaml (its `netem` key)
  std::uint64_t seed = 1;
  /// The netem string in effect (netem, or the profile's, resolved at load time).
  std::string resolved = "";
};

/// servo: the servo thread.
struct ServoSection {
  double rate_hz = 1000.0;
  ServoThreadConfig thread{};
  std::string estimator = "imm";  ///< sender-side estimator: "imm" (IMM jerk bank), "kf4" (thesis' adaptive 4-state KF) or "finite-difference"
  /// Run the host baseline (host_baseline.hpp) beside the servo, at its priority and CPU, in
  /// alternate windows of host_baseline_window, and report the servo against it.
  bool host_baseline = true;
  core::Nanos host_baseline_window{std::chrono::milliseconds(500)};
};

/// log: what the site records for offline comparison.
struct LogSection {
  std::string position_csv = "";  ///< t,x,y,z,fx,fy,fz,status,envelope per logged tick (host monotonic s); "" = none
  int every_n_ticks = 1;
  std::string stats_json = "";     ///< stats at exit ("" = none; --stats-json overrides)
};

struct HrtcConfig {
  core::Role role = core::Role::mentor;
  std::string name = "";  ///< label in logs and stats (default: the role)
  double duration_s = 0.0;  ///< stop by itself after this long (0 = until SIGINT/SIGTERM)
  NetworkConfig network{};
  DeviceSection device{};
  HandSection hand{};
  ControllerConfig controller{};
  /// controller.passivity, controller.damping_cap_n_s_mm, controller.observer_window_s
  /// (the period is set from servo.rate_hz).
  PassivityConfig passivity{};
  /// controller.oscillation_threshold_n, controller.oscillation_min_hz.
  OscillationConfig oscillation{};
  PredictorSection predictor{};
  JitterBufferSection jitter_buffer{};
  EmulatorSection emulator{};
  ServoSection servo{};
  LogSection log{};
  std::string source = "";  ///< the file it came from
};

/// Parses YAML text; `source` names it in errors, `base_dir` resolves relative paths
/// (netem profiles, CSV files). Overrides are applied before validation. Throws ConfigError.
[[nodiscard]] HrtcConfig parse_config(std::string_view yaml, const std::string& source,
                                      const std::filesystem::path& base_dir = {},
                                      const std::vector<ConfigOverride>& overrides = {});
/// Reads and parses a config file; throws ConfigError (also for an unreadable file).
[[nodiscard]] HrtcConfig load_config(const std::filesystem::path& path,
                                     const std::vector<ConfigOverride>& overrides = {});

/// Reads a netem profile file (configs/netem/<name>.yaml) and returns its netem string.
[[nodiscard]] std::string load_netem_profile(const std::filesystem::path& path);

}  // namespace telementor::hrtc
