#include "telementor/error.hpp"
#include "telementor/hrtc/config.hpp"

#include <cmath>
#include <optional>
#include <utility>

#include "telementor/core/transport.hpp"
#include "telementor/hrtc/yaml_map.hpp"

namespace telementor::hrtc {

namespace {

void check_endpoint(YamlMap& m, const char* key, const std::string& value, bool allow_empty) {
  if (allow_empty && value.empty()) return;
  try {
    (void)core::Endpoint::parse(value);
  } catch (const std::exception& e) {
    m.fail(m.find(key), std::string("expected an IPv4 a.b.c.d:port address (") + e.what() + ")", key);
  }
}

void read_schedule(YamlMap& parent, ControllerConfig& c) {
  YAML::Node n = parent.find("gain_schedule");
  if (!n) return;
  if (!n.IsSequence() || n.size() == 0)
    parent.fail(n, "expected a list of {delay_ms, kp_n_mm, kd_n_s_mm} rows", "gain_schedule");
  std::vector<GainPoint> rows;
  for (std::size_t i = 0; i < n.size(); ++i) {
    YamlMap row(n[i], parent.dotted("gain_schedule") + "[" + std::to_string(i) + "]", parent.file());
    GainPoint p;
    row.number("delay_ms", p.delay_ms, 0.0, 10000.0, "ms");
    row.number("kp_n_mm", p.gains.kp_n_mm, 0.0, 10.0, "N/mm");
    row.number("kd_n_s_mm", p.gains.kd_n_s_mm, 0.0, 1.0, "N·s/mm");
    row.done();
    if (!rows.empty() && !(p.delay_ms > rows.back().delay_ms))
      row.fail(n[i], "delay_ms must increase from row to row");
    rows.push_back(p);
  }
  c.schedule = GainSchedule(std::move(rows));
}

void read_network(YamlMap& top, const std::filesystem::path& base_dir, NetworkConfig& n) {
  YamlMap net = top.map("network");
  net.string("local", n.local);
  net.string("peer", n.peer);
  net.string("ve_listen", n.ve_listen);
  // Floors, not just > 0: 1e-300 Hz would be a period no clock can hold (issue 19).
  net.number("ve_status_rate_hz", n.ve_status_rate_hz, 0.1, 1000.0, "Hz");
  net.number("ve_kp_max_n_mm", n.ve_kp_max_n_mm, 0.0, 10.0, "N/mm");
  net.number("ve_kd_max_n_s_mm", n.ve_kd_max_n_s_mm, 0.0, 1.0, "N·s/mm");
  net.string("ve_token_file", n.ve_token_file);
  if (!n.ve_token_file.empty()) n.ve_token_file = (base_dir / n.ve_token_file).lexically_normal().string();
  net.positive("ve_handshake_timeout_s", n.ve_handshake_timeout_s, 60.0, "s");
  net.number("send_rate_hz", n.send_rate_hz, 1.0, 20000.0, "Hz");
  net.positive("handshake_timeout_s", n.handshake_timeout_s, 60.0, "s");
  net.positive("clock_sync_interval_s", n.clock_sync_interval_s, 3600.0, "s");
  check_endpoint(net, "local", n.local, false);
  check_endpoint(net, "peer", n.peer, false);
  check_endpoint(net, "ve_listen", n.ve_listen, true);
  net.boolean("authenticate", n.authenticate);
  net.choice("send_from", n.send_from, {{"channel", link::SendThread::channel}, {"servo", link::SendThread::servo}});
  net.string("key_file", n.key_file);
  if (!n.key_file.empty()) n.key_file = (base_dir / n.key_file).lexically_normal().string();
  for (const auto& [key, out] : {std::pair{"session_id", &n.session_id}, std::pair{"key_id", &n.key_id}}) {
    std::uint64_t v = *out;
    net.unsigned64(key, v);
    if (v > 0xffffffffULL) net.fail(net.find(key), "must be in [0, 4294967295], got " + std::to_string(v), key);
    *out = static_cast<std::uint32_t>(v);
  }
  net.done();
}

void read_servo(YamlMap& top, ServoSection& s) {
  YamlMap servo = top.map("servo");
  servo.number("rate_hz", s.rate_hz, 1.0, 20000.0, "Hz");
  s.thread.period = core::from_seconds(1.0 / s.rate_hz);
  servo.boolean("realtime", s.thread.realtime);
  servo.integer("priority", s.thread.priority, 1, 99);
  servo.integer("cpu", s.thread.cpu, -1, 1023);
  servo.boolean("lock_memory", s.thread.lock_memory);
  servo.named("realtime_policy", s.thread.realtime_policy,
              [](const std::string& t) { return core::parse_realtime_policy(t); }, "best_effort, enforce");
  servo.boolean("host_baseline", s.host_baseline);
  double window_s = core::to_seconds(s.host_baseline_window);
  servo.number("host_baseline_window_s", window_s, 0.05, 60.0, "s");
  s.host_baseline_window = core::from_seconds(window_s);
  servo.choice("estimator", s.estimator, {{"imm", std::string("imm")}, {"kf4", std::string("kf4")}, {"finite-difference", std::string("finite-difference")}});
  servo.done();
}

void read_device(YamlMap& top, const std::filesystem::path& base_dir, DeviceSection& d) {
  YamlMap dev = top.map("device");
  SimulatedDeviceConfig& sim = d.simulated;
  dev.choice("type", d.type, {{"simulated", DeviceSection::Type::simulated}, {"replay", DeviceSection::Type::replay}});
  dev.string("name", sim.name);
  dev.vec3("mass_kg", sim.mass_kg, 1e-3, 100.0, "kg");
  dev.vec3("damping_kg_s", sim.damping_kg_s, 0.0, 1000.0, "kg/s");
  dev.positive("force_limit_n", sim.force_limit_n, 100.0, "N");
  dev.vec3("workspace_min_mm", sim.workspace.min_mm, -1000.0, 1000.0, "mm");
  dev.vec3("workspace_max_mm", sim.workspace.max_mm, -1000.0, 1000.0, "mm");
  dev.vec3("start_mm", sim.start_mm, -1000.0, 1000.0, "mm");
  dev.choice("sensor", d.sensor, {{"omni", std::string("omni")}, {"ideal", std::string("ideal")}, {"grid", std::string("grid")}});
  dev.positive("grid_step_mm", d.grid_step_mm, 100.0, "mm");
  dev.string("replay_csv", d.replay_csv);
  dev.boolean("replay_loop", d.replay_loop);
  if (!(sim.workspace.min_mm.array() < sim.workspace.max_mm.array()).all())
    dev.fail(dev.find("workspace_max_mm"), "must be above workspace_min_mm on every axis", "workspace_max_mm");
  if (d.type == DeviceSection::Type::replay) {
    if (d.replay_csv.empty()) dev.fail(dev.find("type"), "type replay needs replay_csv", "replay_csv");
    d.replay_csv = (base_dir / d.replay_csv).lexically_normal().string();
    if (!std::filesystem::exists(d.replay_csv)) dev.fail(dev.find("replay_csv"), "no such file: " + d.replay_csv, "replay_csv");
  }
  dev.done();
}

// The script a hand follows must be there and make sense for its mode.
void check_hand_script(YamlMap& hand, const std::filesystem::path& base_dir, HandSection& h) {
  const bool moves = h.mode != HandSection::Mode::none && h.mode != HandSection::Mode::passive;
  if (h.script == HandSection::Script::via_points && h.via_points_mm.size() < 2 && moves)
    hand.fail(hand.find("script"), "script via_points needs at least 2 via_points_mm", "via_points_mm");
  if (h.script == HandSection::Script::csv && moves) {
    if (h.csv.empty()) hand.fail(hand.find("script"), "script csv needs a csv file", "csv");
    h.csv = (base_dir / h.csv).lexically_normal().string();
    if (!std::filesystem::exists(h.csv)) hand.fail(hand.find("csv"), "no such file: " + h.csv, "csv");
  }
  if (h.script == HandSection::Script::letters) {
    try {
      (void)letters_script(h.text, h.height_mm, h.speed_mm_s, h.lift_mm, h.centre_mm);
    } catch (const InvalidArgument& e) {
      hand.fail(hand.find("text"), e.what(), "text");
    }
  }
}

void read_hand(YamlMap& top, const std::filesystem::path& base_dir, HandSection& h) {
  YamlMap hand = top.map("hand");
  hand.choice("mode", h.mode, {{"none", HandSection::Mode::none}, {"scripted", HandSection::Mode::scripted},
                               {"passive", HandSection::Mode::passive}, {"active", HandSection::Mode::active}});
  hand.choice("script", h.script, {{"letters", HandSection::Script::letters},
                                   {"via_points", HandSection::Script::via_points}, {"csv", HandSection::Script::csv}});
  hand.string("text", h.text);
  hand.positive("height_mm", h.height_mm, 500.0, "mm");
  hand.number("lift_mm", h.lift_mm, 0.0, 100.0, "mm");
  hand.positive("speed_mm_s", h.speed_mm_s, 5000.0, "mm/s");
  hand.vec3("centre_mm", h.centre_mm, -1000.0, 1000.0, "mm");
  hand.string("csv", h.csv);
  hand.number("stiffness_n_mm", h.impedance.stiffness_n_mm, 0.0, 10.0, "N/mm");
  hand.number("damping_n_s_mm", h.impedance.damping_n_s_mm, 0.0, 1.0, "N·s/mm");
  hand.number("max_force_n", h.impedance.max_force_n, 0.0, 100.0, "N");
  hand.vec3("offset_mm", h.offset_mm, -200.0, 200.0, "mm");
  hand.positive("scale", h.scale, 10.0);
  hand.number("lag_s", h.lag_s, -10.0, 10.0, "s");
  if (YAML::Node vp = hand.find("via_points_mm")) {
    if (!vp.IsSequence()) hand.fail(vp, "expected a list of [x, y, z] points, mm", "via_points_mm");
    h.via_points_mm.clear();
    for (std::size_t i = 0; i < vp.size(); ++i)
      h.via_points_mm.push_back(hand.to_vec3(vp[i], "via_points_mm", -1000.0, 1000.0, "mm"));
  }
  check_hand_script(hand, base_dir, h);
  hand.done();
}

void read_controller(YamlMap& top, HrtcConfig& hc) {
  ControllerConfig& c = hc.controller;
  YamlMap ctl = top.map("controller");
  read_schedule(ctl, c);
  ctl.number("ramp_up_s", c.ramp_up_s, 0.0, 60.0, "s");
  ctl.number("ramp_down_s", c.ramp_down_s, 0.0, 60.0, "s");
  ctl.number("delay_filter_s", c.delay_filter_s, 0.0, 60.0, "s");
  // Time-domain passivity (hrtc/passivity.hpp).
  PassivityConfig& p = hc.passivity;
  ctl.choice("passivity", p.mode, {{"off", PassivityMode::off}, {"tdpa", PassivityMode::tdpa}});
  ctl.positive("damping_cap_n_s_mm", p.damping_cap_n_s_mm, 1.0, "N·s/mm");
  double window_s = core::to_seconds(p.window);
  ctl.positive("observer_window_s", window_s, 60.0, "s");
  p.window = core::from_seconds(window_s);
  double window_delay_ms = core::to_ms(p.window_delay);
  ctl.number("observer_window_delay_ms", window_delay_ms, 0.0, 60000.0, "ms");
  p.window_delay = core::from_seconds(window_delay_ms / 1e3);
  double release_s = core::to_seconds(p.release);
  ctl.number("passivity_release_s", release_s, 0.0, 1.0, "s");
  p.release = core::from_seconds(release_s);
  p.period = hc.servo.thread.period;
  if (p.window < p.period)
    ctl.fail(ctl.find("observer_window_s"), "must be at least one servo period", "observer_window_s");
  OscillationConfig& o = hc.oscillation;
  ctl.positive("oscillation_threshold_n", o.threshold_n, 100.0, "N");
  ctl.positive("oscillation_min_hz", o.min_hz, 500.0, "Hz");
  ctl.number("stall_gap_s", c.stall_gap_s, 0.0, 60.0, "s");
  ctl.number("peer_starving_ease_s", c.peer_starving_ease_s, 0.0, 60.0, "s");
  ctl.number("peer_starving_recover_s", c.peer_starving_recover_s, 0.0, 60.0, "s");
  ctl.number("peer_starving_gain", c.peer_starving_gain, 0.0, 1.0);
  ctl.done();
}

// Method auto's mixture (predictor/method_selector.hpp); the defaults are the sweep's best.
void read_auto(YamlMap& pred, predictor::RemotePredictorConfig& pc) {
  YamlMap au = pred.map("auto");
  predictor::AutoSelectConfig& a = pc.auto_select;
  // The methods' one name table (predictor::parse_method), less auto itself.
  au.named(
      "initial", pc.auto_initial,
      [](const std::string& t) -> std::optional<predictor::Method> {
        const std::optional<predictor::Method> m = predictor::parse_method(t);
        return m && *m != predictor::Method::auto_select ? m : std::nullopt;
      },
      "none, first-order, kf4 or adaptive");
  au.choice("combination", a.combination,
            {{"min_variance", predictor::Combination::min_variance}, {"softmin", predictor::Combination::softmin}});
  au.positive("forgetting_s", a.forgetting_s, 3600.0, "s");
  au.number("settle_s", a.settle_s, 0.0, 60.0, "s");
  au.number("high_order_after_horizons", a.high_order_after_horizons, 0.0, 1000.0);
  au.number("unseen_motion_ratio", a.unseen_motion_ratio, 0.0, 1e6);
  au.number("hold_gate_kf4_ratio", a.hold_gate_kf4_ratio, 0.0, 1e6);
  au.number("mixture_shrink_horizons", a.mixture_shrink_horizons, 0.0, 1e6);
  au.number("crossfade_s", a.crossfade_s, 0.0, 10.0, "s");
  au.positive("horizon_change_keep", a.horizon_change_keep, 1.0);
  au.number("ridge", a.ridge, 0.0, 1.0);
  au.number("adaptive_ridge", a.adaptive_ridge, 1.0, 1e9);
  au.number("softmin_temperature", a.softmin_temperature, 0.0, 100.0);
  au.number("hysteresis", a.hysteresis, 0.0, 0.99);
  au.number("floor_mm2", a.floor_mm2, 0.0, 1e6, "mm²");
  au.boolean("blends", a.blends);
  au.boolean("gate_skips_crossfade", a.gate_skips_crossfade);
  au.boolean("gate_trusts_skill", a.gate_trusts_skill);
  au.done();
}

void read_predictor(YamlMap& top, PredictorSection& p) {
  YamlMap pred = top.map("predictor");
  predictor::RemotePredictorConfig& pc = p.config;
  pred.named("method", pc.method, [](const std::string& t) { return predictor::parse_method(t); }, predictor::method_names());
  pred.number("jerk_rate_per_s", pc.jerk_rate_per_s, 0.0, 1000.0, "1/s");
  pred.positive("speed_threshold_mm_s", pc.adaptive.speed_threshold_mm_s, 1e5, "mm/s");
  if (YAML::Node g = pred.find("gain")) {
    pc.adaptive.gain = pred.to_number(g, "gain", "");
    if (!(pc.adaptive.gain > 0.5 && pc.adaptive.gain < 1.0)) pred.fail(g, "α must be in (0.5, 1) (Eq. 3.50)", "gain");
  }
  pred.number("blend_in_s", pc.adaptive.blend_in_s, 0.0, 10.0, "s");
  pred.number("blend_out_s", pc.adaptive.blend_out_s, 0.0, 10.0, "s");
  pred.integer("ls_window", pc.adaptive.ls_window, 2, 1000);
  pred.number("bandwidth_hz", p.bandwidth_hz, 0.0, 500.0, "Hz");
  pred.number("bandwidth_cycles", p.bandwidth_cycles, 0.0, 100.0, "cycles");
  read_auto(pred, pc);
  pred.done();
}

void read_jitter_buffer(YamlMap& top, JitterBufferSection& j) {
  YamlMap jb = top.map("jitter_buffer");
  jb.choice("mode", j.measured, {{"measured", true}, {"preset", false}});
  jb.positive("preset_max_delay_ms", j.preset_max_delay_ms, 10000.0, "ms");
  if (YAML::Node p = jb.find("percentile")) {
    j.percentile = jb.to_number(p, "percentile", "");
    if (!(j.percentile > 0.0 && j.percentile <= 1.0)) jb.fail(p, "must be in (0, 1]", "percentile");
  }
  jb.number("margin_ms", j.margin_ms, 0.0, 1000.0, "ms");
  jb.number("hysteresis_ms", j.hysteresis_ms, 0.0, 1000.0, "ms");
  jb.integer("window", j.window, 1, 1000000);
  jb.integer("min_samples", j.min_samples, 1, 1000000);
  jb.positive("update_interval_ms", j.update_interval_ms, 60000.0, "ms");
  jb.positive("min_max_delay_ms", j.min_max_delay_ms, 10000.0, "ms");
  jb.positive("max_max_delay_ms", j.max_max_delay_ms, 10000.0, "ms");
  jb.integer("max_missing_steps", j.max_missing_steps, 0, 100000);
  jb.integer("capacity", j.capacity, 16, 1 << 22);
  if (j.min_max_delay_ms > j.max_max_delay_ms)
    jb.fail(jb.find("min_max_delay_ms"), "must not exceed max_max_delay_ms", "min_max_delay_ms");
  jb.done();
}

void read_emulator(YamlMap& top, const std::filesystem::path& base_dir, EmulatorSection& e) {
  YamlMap emu = top.map("emulator");
  emu.string("netem", e.netem);
  emu.string("profile", e.profile);
  emu.unsigned64("seed", e.seed);
  if (!e.netem.empty() && !e.profile.empty()) emu.fail(emu.find("profile"), "give either netem or profile, not both", "profile");
  e.resolved = e.netem;
  if (!e.profile.empty()) {
    const std::filesystem::path p = base_dir / "netem" / (e.profile + ".yaml");
    if (!std::filesystem::exists(p)) emu.fail(emu.find("profile"), "no profile file " + p.string(), "profile");
    e.resolved = load_netem_profile(p);
  }
  emu.done();
}

void read_log(YamlMap& top, LogSection& l) {
  YamlMap log = top.map("log");
  log.string("position_csv", l.position_csv);
  log.integer("every_n_ticks", l.every_n_ticks, 1, 1000000);
  log.string("stats_json", l.stats_json);
  log.done();
}

HrtcConfig read(const YAML::Node& root, const std::string& file, const std::filesystem::path& base_dir) {
  HrtcConfig c;
  c.source = file;
  YamlMap top(root, "", file);
  top.choice("role", c.role, {{"mentor", core::Role::mentor}, {"trainee", core::Role::trainee}});
  top.string("name", c.name);
  top.number("duration_s", c.duration_s, 0.0, 1e7, "s");
  read_network(top, base_dir, c.network);
  read_servo(top, c.servo);
  if (c.network.send_rate_hz > c.servo.rate_hz + 1e-9) {
    YamlMap net = top.map("network");
    net.fail(net.find("send_rate_hz"), "must not exceed servo.rate_hz (" + std::to_string(c.servo.rate_hz) + ")", "send_rate_hz");
  }
  read_device(top, base_dir, c.device);
  read_hand(top, base_dir, c.hand);
  read_controller(top, c);
  read_predictor(top, c.predictor);
  read_jitter_buffer(top, c.jitter_buffer);
  {
    // The playout ring must hold max_max_delay plus M + 2 servo periods of samples: raise
    // `capacity` (a minimum) to that, so every servo.rate_hz in the documented range runs.
    JitterBufferSection& j = c.jitter_buffer;
    const double period_s = 1.0 / c.servo.rate_hz;
    const double needed = std::ceil((j.max_max_delay_ms * 1e-3 + period_s * (j.max_missing_steps + 2)) / period_s) + 1;  // + 1: the period rounds to ns
    if (needed > static_cast<double>(j.capacity)) j.capacity = static_cast<int>(needed);
  }
  read_emulator(top, base_dir, c.emulator);
  read_log(top, c.log);
  top.done();
  if (c.name.empty()) c.name = std::string(to_string(c.role));
  return c;
}

}  // namespace

HrtcConfig parse_config(std::string_view yaml, const std::string& source, const std::filesystem::path& base_dir,
                        const std::vector<ConfigOverride>& overrides) {
  YAML::Node root = parse_yaml(yaml, source);
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(source, 1, 1, "", "expected a mapping (key: value lines) at the top");
  apply_config_overrides(root, overrides);
  try {
    return read(root, source, base_dir);
  } catch (const ConfigError& e) {
    rethrow_for_overrides(e, overrides);
  }
}

HrtcConfig load_config(const std::filesystem::path& path, const std::vector<ConfigOverride>& overrides) {
  return parse_config(read_text_file(path), path.string(), path.parent_path(), overrides);
}

std::string load_netem_profile(const std::filesystem::path& path) {
  const std::string file = path.string();
  const YAML::Node root = parse_yaml(read_text_file(path), file);
  YamlMap m(root, "", file);
  std::string netem;
  std::string description;
  m.string("description", description);
  m.string("netem", netem);
  m.done();
  if (netem.empty()) m.fail(root, "a profile needs a non-empty netem string", "netem");
  return netem;
}

}  // namespace telementor::hrtc
