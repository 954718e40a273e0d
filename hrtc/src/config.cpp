#include "telementor/error.hpp"
#include "telementor/hrtc/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <utility>

#include "telementor/core/transport.hpp"

namespace telementor::hrtc {

namespace {

// One YAML mapping being read: records which keys the program knows so that any other
// key is an error, and turns every conversion failure into a ConfigError at its mark.
class Map {
 public:
  Map(YAML::Node node, std::string path, const std::string& file) : node_(std::move(node)), path_(std::move(path)), file_(file) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) fail(node_, "expected a mapping (key: value lines)");
  }

  [[noreturn]] void fail(const YAML::Node& at, const std::string& problem, const std::string& key = "") const {
    const YAML::Mark m = at.Mark();
    throw ConfigError(file_, m.is_null() ? 0 : m.line + 1, m.is_null() ? 0 : m.column + 1, dotted(key), problem);
  }
  [[nodiscard]] std::string dotted(const std::string& key) const {
    if (key.empty()) return path_;
    return path_.empty() ? key : path_ + "." + key;
  }

  // The value under `key`, or an undefined node (and the key is now known).
  YAML::Node find(const char* key) {
    known_.emplace_back(key);
    if (!node_ || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    for (auto it = node_.begin(); it != node_.end(); ++it)
      if (it->first.Scalar() == key) return it->second;
    return YAML::Node(YAML::NodeType::Undefined);
  }

  void number(const char* key, double& out, double lo, double hi, const char* unit = "") {
    YAML::Node n = find(key);
    if (!n) return;
    out = to_number(n, key, unit);
    if (!(out >= lo && out <= hi)) fail(n, "must be in [" + shortest(lo) + ", " + shortest(hi) + "]" + unit_suffix(unit) + ", got " + n.Scalar(), key);
  }
  // A strictly positive number up to hi.
  void positive(const char* key, double& out, double hi, const char* unit = "") {
    YAML::Node n = find(key);
    if (!n) return;
    out = to_number(n, key, unit);
    if (!(out > 0.0 && out <= hi)) fail(n, "must be > 0 and <= " + shortest(hi) + unit_suffix(unit) + ", got " + n.Scalar(), key);
  }
  void integer(const char* key, int& out, int lo, int hi) {
    YAML::Node n = find(key);
    if (!n) return;
    long long v = 0;
    if (!n.IsScalar() || !parse_int(n.Scalar(), v)) fail(n, "expected an integer, got " + describe(n), key);
    if (v < lo || v > hi) fail(n, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + n.Scalar(), key);
    out = static_cast<int>(v);
  }
  void unsigned64(const char* key, std::uint64_t& out) {
    YAML::Node n = find(key);
    if (!n) return;
    long long v = 0;
    if (!n.IsScalar() || !parse_int(n.Scalar(), v) || v < 0) fail(n, "expected a non-negative integer, got " + describe(n), key);
    out = static_cast<std::uint64_t>(v);
  }
  void boolean(const char* key, bool& out) {
    YAML::Node n = find(key);
    if (!n) return;
    const std::string s = n.IsScalar() ? n.Scalar() : "";
    if (s == "true" || s == "yes" || s == "on") out = true;
    else if (s == "false" || s == "no" || s == "off") out = false;
    else fail(n, "expected true or false, got " + describe(n), key);
  }
  void string(const char* key, std::string& out) {
    YAML::Node n = find(key);
    if (!n) return;
    if (n.IsNull()) {
      out.clear();
      return;
    }
    if (!n.IsScalar()) fail(n, "expected a string, got " + describe(n), key);
    out = n.Scalar();
  }
  template <class E>
  void choice(const char* key, E& out, std::initializer_list<std::pair<const char*, E>> options) {
    YAML::Node n = find(key);
    if (!n) return;
    std::string list;
    for (const auto& [name, value] : options) {
      if (n.IsScalar() && n.Scalar() == name) {
        out = value;
        return;
      }
      list += (list.empty() ? "" : ", ") + std::string(name);
    }
    fail(n, "expected one of " + list + ", got " + describe(n), key);
  }
  // A scalar named by `parse` (text -> std::optional<E>); `expected` lists the names for the error.
  template <class E, class Parse>
  void named(const char* key, E& out, Parse parse, const std::string& expected) {
    YAML::Node n = find(key);
    if (!n) return;
    const std::optional<E> v = n.IsScalar() ? parse(n.Scalar()) : std::nullopt;
    if (!v) fail(n, "expected one of " + expected + ", got " + describe(n), key);
    out = *v;
  }
  void vec3(const char* key, Vec3& out, double lo, double hi, const char* unit = "") {
    YAML::Node n = find(key);
    if (!n) return;
    out = to_vec3(n, key, lo, hi, unit);
  }
  [[nodiscard]] Vec3 to_vec3(const YAML::Node& n, const std::string& key, double lo, double hi, const char* unit) const {
    if (!n.IsSequence() || n.size() != 3) fail(n, std::string("expected [x, y, z]") + unit_suffix(unit) + ", got " + describe(n), key);
    Vec3 v;
    for (std::size_t i = 0; i < 3; ++i) {
      v[static_cast<int>(i)] = to_number(n[i], key, unit);
      if (!(v[static_cast<int>(i)] >= lo && v[static_cast<int>(i)] <= hi))
        fail(n[i], "components must be in [" + shortest(lo) + ", " + shortest(hi) + "]" + unit_suffix(unit), key);
    }
    return v;
  }
  Map map(const char* key) {
    YAML::Node n = find(key);
    return Map(n, dotted(key), file_);
  }
  // Every key present must have been asked for.
  void done() const {
    if (!node_ || !node_.IsMap()) return;
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const std::string k = it->first.Scalar();
      if (std::find(known_.begin(), known_.end(), k) == known_.end()) {
        std::string list;
        for (const std::string& s : known_) list += (list.empty() ? "" : ", ") + s;
        fail(it->first, "unknown key (expected one of: " + list + ")", k);
      }
    }
  }

  [[nodiscard]] const std::string& file() const noexcept { return file_; }

  [[nodiscard]] double to_number(const YAML::Node& n, const std::string& key, const char* unit) const {
    if (!n.IsScalar()) fail(n, std::string("expected a number") + unit_suffix(unit) + ", got " + describe(n), key);
    const std::string& s = n.Scalar();
    double v = 0.0;
    std::size_t used = 0;
    try {
      v = std::stod(s, &used);
    } catch (...) {
      used = 0;
    }
    if (used == 0 || used != s.size() || !std::isfinite(v))
      fail(n, std::string("expected a finite number") + unit_suffix(unit) + ", got '" + s + "'", key);
    return v;
  }

 private:
  static std::string unit_suffix(const char* unit) { return unit[0] != '\0' ? std::string(" ") + unit : ""; }
  static std::string shortest(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  }
  static bool parse_int(const std::string& s, long long& v) {
    try {
      std::size_t used = 0;
      v = std::stoll(s, &used, 10);
      return used == s.size();
    } catch (...) {
      return false;
    }
  }
  static std::string describe(const YAML::Node& n) {
    if (n.IsScalar()) return "'" + n.Scalar() + "'";
    if (n.IsSequence()) return "a list";
    if (n.IsMap()) return "a mapping";
    return "nothing";
  }

  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  std::vector<std::string> known_;
};

void check_endpoint(Map& m, const char* key, const std::string& value, bool allow_empty) {
  if (allow_empty && value.empty()) return;
  try {
    (void)core::Endpoint::parse(value);
  } catch (const std::exception& e) {
    m.fail(m.find(key), std::string("expected an IPv4 a.b.c.d:port address (") + e.what() + ")", key);
  }
}

void read_schedule(Map& parent, ControllerConfig& c) {
  YAML::Node n = parent.find("gain_schedule");
  if (!n) return;
  if (!n.IsSequence() || n.size() == 0)
    parent.fail(n, "expected a list of {delay_ms, kp_n_mm, kd_n_s_mm} rows", "gain_schedule");
  std::vector<GainPoint> rows;
  for (std::size_t i = 0; i < n.size(); ++i) {
    Map row(n[i], parent.dotted("gain_schedule") + "[" + std::to_string(i) + "]", parent.file());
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

HrtcConfig read(const YAML::Node& root, const std::string& file, const std::filesystem::path& base_dir) {
  HrtcConfig c;
  c.source = file;
  Map top(root, "", file);
  top.choice("role", c.role, {{"mentor", core::Role::mentor}, {"trainee", core::Role::trainee}});
  top.string("name", c.name);
  top.number("duration_s", c.duration_s, 0.0, 1e7, "s");

  Map net = top.map("network");
  net.string("local", c.network.local);
  net.string("peer", c.network.peer);
  net.string("ve_listen", c.network.ve_listen);
  net.positive("ve_status_rate_hz", c.network.ve_status_rate_hz, 1000.0, "Hz");
  net.number("ve_kp_max_n_mm", c.network.ve_kp_max_n_mm, 0.0, 10.0, "N/mm");
  net.number("ve_kd_max_n_s_mm", c.network.ve_kd_max_n_s_mm, 0.0, 1.0, "N·s/mm");
  net.positive("send_rate_hz", c.network.send_rate_hz, 20000.0, "Hz");
  net.positive("handshake_timeout_s", c.network.handshake_timeout_s, 60.0, "s");
  net.positive("clock_sync_interval_s", c.network.clock_sync_interval_s, 3600.0, "s");
  check_endpoint(net, "local", c.network.local, false);
  check_endpoint(net, "peer", c.network.peer, false);
  check_endpoint(net, "ve_listen", c.network.ve_listen, true);
  net.boolean("authenticate", c.network.authenticate);
  net.string("key_file", c.network.key_file);
  if (!c.network.key_file.empty()) c.network.key_file = (base_dir / c.network.key_file).lexically_normal().string();
  for (const auto& [key, out] : {std::pair{"session_id", &c.network.session_id}, std::pair{"key_id", &c.network.key_id}}) {
    std::uint64_t v = *out;
    net.unsigned64(key, v);
    if (v > 0xffffffffULL) net.fail(net.find(key), "must be in [0, 4294967295], got " + std::to_string(v), key);
    *out = static_cast<std::uint32_t>(v);
  }
  net.done();

  Map servo = top.map("servo");
  servo.positive("rate_hz", c.servo.rate_hz, 20000.0, "Hz");
  c.servo.thread.period = core::from_seconds(1.0 / c.servo.rate_hz);
  servo.boolean("realtime", c.servo.thread.realtime);
  servo.integer("priority", c.servo.thread.priority, 1, 99);
  servo.integer("cpu", c.servo.thread.cpu, -1, 1023);
  servo.boolean("lock_memory", c.servo.thread.lock_memory);
  servo.named("realtime_policy", c.servo.thread.realtime_policy,
              [](const std::string& t) { return core::parse_realtime_policy(t); }, "best_effort, enforce");
  servo.choice("estimator", c.servo.estimator, {{"kf4", std::string("kf4")}, {"finite-difference", std::string("finite-difference")}});
  servo.done();
  if (c.network.send_rate_hz > c.servo.rate_hz + 1e-9)
    net.fail(net.find("send_rate_hz"), "must not exceed servo.rate_hz (" + std::to_string(c.servo.rate_hz) + ")", "send_rate_hz");

  Map dev = top.map("device");
  dev.choice("type", c.device.type, {{"simulated", DeviceSection::Type::simulated}, {"replay", DeviceSection::Type::replay}});
  dev.string("name", c.device.simulated.name);
  dev.vec3("mass_kg", c.device.simulated.mass_kg, 1e-3, 100.0, "kg");
  dev.vec3("damping_kg_s", c.device.simulated.damping_kg_s, 0.0, 1000.0, "kg/s");
  dev.positive("force_limit_n", c.device.simulated.force_limit_n, 100.0, "N");
  dev.vec3("workspace_min_mm", c.device.simulated.workspace.min_mm, -1000.0, 1000.0, "mm");
  dev.vec3("workspace_max_mm", c.device.simulated.workspace.max_mm, -1000.0, 1000.0, "mm");
  dev.vec3("start_mm", c.device.simulated.start_mm, -1000.0, 1000.0, "mm");
  dev.choice("sensor", c.device.sensor, {{"omni", std::string("omni")}, {"ideal", std::string("ideal")}, {"grid", std::string("grid")}});
  dev.positive("grid_step_mm", c.device.grid_step_mm, 100.0, "mm");
  dev.string("replay_csv", c.device.replay_csv);
  dev.boolean("replay_loop", c.device.replay_loop);
  if (!(c.device.simulated.workspace.min_mm.array() < c.device.simulated.workspace.max_mm.array()).all())
    dev.fail(dev.find("workspace_max_mm"), "must be above workspace_min_mm on every axis", "workspace_max_mm");
  if (c.device.type == DeviceSection::Type::replay) {
    if (c.device.replay_csv.empty()) dev.fail(dev.find("type"), "type replay needs replay_csv", "replay_csv");
    c.device.replay_csv = (base_dir / c.device.replay_csv).lexically_normal().string();
    if (!std::filesystem::exists(c.device.replay_csv))
      dev.fail(dev.find("replay_csv"), "no such file: " + c.device.replay_csv, "replay_csv");
  }
  dev.done();

  Map hand = top.map("hand");
  hand.choice("mode", c.hand.mode, {{"none", HandSection::Mode::none}, {"scripted", HandSection::Mode::scripted},
                                    {"passive", HandSection::Mode::passive}, {"active", HandSection::Mode::active}});
  hand.choice("script", c.hand.script, {{"letters", HandSection::Script::letters},
                                        {"via_points", HandSection::Script::via_points}, {"csv", HandSection::Script::csv}});
  hand.string("text", c.hand.text);
  hand.positive("height_mm", c.hand.height_mm, 500.0, "mm");
  hand.number("lift_mm", c.hand.lift_mm, 0.0, 100.0, "mm");
  hand.positive("speed_mm_s", c.hand.speed_mm_s, 5000.0, "mm/s");
  hand.vec3("centre_mm", c.hand.centre_mm, -1000.0, 1000.0, "mm");
  hand.string("csv", c.hand.csv);
  hand.number("stiffness_n_mm", c.hand.impedance.stiffness_n_mm, 0.0, 10.0, "N/mm");
  hand.number("damping_n_s_mm", c.hand.impedance.damping_n_s_mm, 0.0, 1.0, "N·s/mm");
  hand.number("max_force_n", c.hand.impedance.max_force_n, 0.0, 100.0, "N");
  hand.vec3("offset_mm", c.hand.offset_mm, -200.0, 200.0, "mm");
  hand.positive("scale", c.hand.scale, 10.0);
  hand.number("lag_s", c.hand.lag_s, -10.0, 10.0, "s");
  if (YAML::Node vp = hand.find("via_points_mm")) {
    if (!vp.IsSequence()) hand.fail(vp, "expected a list of [x, y, z] points, mm", "via_points_mm");
    c.hand.via_points_mm.clear();
    for (std::size_t i = 0; i < vp.size(); ++i)
      c.hand.via_points_mm.push_back(hand.to_vec3(vp[i], "via_points_mm", -1000.0, 1000.0, "mm"));
  }
  if (c.hand.script == HandSection::Script::via_points && c.hand.via_points_mm.size() < 2 &&
      c.hand.mode != HandSection::Mode::none && c.hand.mode != HandSection::Mode::passive)
    hand.fail(hand.find("script"), "script via_points needs at least 2 via_points_mm", "via_points_mm");
  if (c.hand.script == HandSection::Script::csv && c.hand.mode != HandSection::Mode::none &&
      c.hand.mode != HandSection::Mode::passive) {
    if (c.hand.csv.empty()) hand.fail(hand.find("script"), "script csv needs a csv file", "csv");
    c.hand.csv = (base_dir / c.hand.csv).lexically_normal().string();
    if (!std::filesystem::exists(c.hand.csv)) hand.fail(hand.find("csv"), "no such file: " + c.hand.csv, "csv");
  }
  if (c.hand.script == HandSection::Script::letters) {
    try {
      (void)letters_script(c.hand.text, c.hand.height_mm, c.hand.speed_mm_s, c.hand.lift_mm, c.hand.centre_mm);
    } catch (const InvalidArgument& e) {
      hand.fail(hand.find("text"), e.what(), "text");
    }
  }
  hand.done();

  Map ctl = top.map("controller");
  read_schedule(ctl, c.controller);
  ctl.number("ramp_up_s", c.controller.ramp_up_s, 0.0, 60.0, "s");
  ctl.number("ramp_down_s", c.controller.ramp_down_s, 0.0, 60.0, "s");
  ctl.number("delay_filter_s", c.controller.delay_filter_s, 0.0, 60.0, "s");
  ctl.done();

  Map pred = top.map("predictor");
  predictor::RemotePredictorConfig& pc = c.predictor.config;
  pred.named("method", pc.method, [](const std::string& t) { return predictor::parse_method(t); }, predictor::method_names());
  pred.number("jerk_rate_per_s", pc.jerk_rate_per_s, 0.0, 1000.0, "1/s");
  pred.positive("speed_threshold_mm_s", pc.adaptive.speed_threshold_mm_s, 1e5, "mm/s");
  {
    YAML::Node g = pred.find("gain");
    if (g) {
      pc.adaptive.gain = pred.to_number(g, "gain", "");
      if (!(pc.adaptive.gain > 0.5 && pc.adaptive.gain < 1.0)) pred.fail(g, "α must be in (0.5, 1) (Eq. 3.50)", "gain");
    }
  }
  pred.number("blend_in_s", pc.adaptive.blend_in_s, 0.0, 10.0, "s");
  pred.number("blend_out_s", pc.adaptive.blend_out_s, 0.0, 10.0, "s");
  pred.integer("ls_window", pc.adaptive.ls_window, 2, 1000);
  pred.number("bandwidth_hz", c.predictor.bandwidth_hz, 0.0, 500.0, "Hz");
  {
    // Method auto's mixture (predictor/method_selector.hpp); the defaults are the sweep's best.
    Map au = pred.map("auto");
    predictor::AutoSelectConfig& a = pc.auto_select;
    au.choice("combination", a.combination,
              {{"min_variance", predictor::Combination::min_variance}, {"softmin", predictor::Combination::softmin}});
    au.positive("forgetting_s", a.forgetting_s, 3600.0, "s");
    au.number("settle_s", a.settle_s, 0.0, 60.0, "s");
    au.number("high_order_after_horizons", a.high_order_after_horizons, 0.0, 1000.0);
    au.number("crossfade_s", a.crossfade_s, 0.0, 10.0, "s");
    au.positive("horizon_change_keep", a.horizon_change_keep, 1.0);
    au.number("ridge", a.ridge, 0.0, 1.0);
    au.number("softmin_temperature", a.softmin_temperature, 0.0, 100.0);
    au.number("hysteresis", a.hysteresis, 0.0, 0.99);
    au.number("floor_mm2", a.floor_mm2, 0.0, 1e6, "mm²");
    au.boolean("blends", a.blends);
    au.done();
  }
  pred.done();

  Map jb = top.map("jitter_buffer");
  JitterBufferSection& j = c.jitter_buffer;
  jb.choice("mode", j.measured, {{"measured", true}, {"preset", false}});
  jb.positive("preset_max_delay_ms", j.preset_max_delay_ms, 10000.0, "ms");
  {
    YAML::Node p = jb.find("percentile");
    if (p) {
      j.percentile = jb.to_number(p, "percentile", "");
      if (!(j.percentile > 0.0 && j.percentile <= 1.0)) jb.fail(p, "must be in (0, 1]", "percentile");
    }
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

  Map emu = top.map("emulator");
  emu.string("netem", c.emulator.netem);
  emu.string("profile", c.emulator.profile);
  emu.unsigned64("seed", c.emulator.seed);
  if (!c.emulator.netem.empty() && !c.emulator.profile.empty())
    emu.fail(emu.find("profile"), "give either netem or profile, not both", "profile");
  c.emulator.resolved = c.emulator.netem;
  if (!c.emulator.profile.empty()) {
    const std::filesystem::path p = base_dir / "netem" / (c.emulator.profile + ".yaml");
    if (!std::filesystem::exists(p)) emu.fail(emu.find("profile"), "no profile file " + p.string(), "profile");
    c.emulator.resolved = load_netem_profile(p);
  }
  emu.done();

  Map log = top.map("log");
  log.string("position_csv", c.log.position_csv);
  log.integer("every_n_ticks", c.log.every_n_ticks, 1, 1000000);
  log.string("stats_json", c.log.stats_json);
  log.done();

  top.done();
  if (c.name.empty()) c.name = std::string(to_string(c.role));
  return c;
}

YAML::Node parse_yaml(std::string_view text, const std::string& source) {
  try {
    return YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    throw ConfigError(source, e.mark.is_null() ? 0 : e.mark.line + 1, e.mark.is_null() ? 0 : e.mark.column + 1, "",
                      "not valid YAML: " + e.msg);
  }
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path.string(), 0, 0, "", "cannot open the file");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

HrtcConfig parse_config(std::string_view yaml, const std::string& source, const std::filesystem::path& base_dir,
                        const std::vector<ConfigOverride>& overrides) {
  YAML::Node root = parse_yaml(yaml, source);
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(source, 1, 1, "", "expected a mapping (key: value lines) at the top");
  for (const ConfigOverride& o : overrides) {
    const std::string where = "--set " + o.key + "=" + o.value;
    if (o.key.empty()) throw ConfigError(where, 0, 0, "", "empty key");
    YAML::Node value = parse_yaml(o.value, where);
    // Walk/create the maps down to the last component.
    std::vector<std::string> parts;
    std::size_t start = 0;
    while (true) {
      const std::size_t dot = o.key.find('.', start);
      parts.push_back(o.key.substr(start, dot - start));
      if (dot == std::string::npos) break;
      start = dot + 1;
    }
    // yaml-cpp nodes are handles: re-seat a chain of handles from the root down.
    std::vector<YAML::Node> chain{root};
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node child = chain.back()[parts[i]];
      if (!child.IsDefined() || child.IsNull()) {
        chain.back()[parts[i]] = YAML::Node(YAML::NodeType::Map);
        child = chain.back()[parts[i]];
      }
      if (!child.IsMap()) throw ConfigError(where, 0, 0, o.key, "'" + parts[i] + "' is not a section");
      chain.push_back(child);
    }
    chain.back()[parts.back()] = value;
  }
  try {
    return read(root, source, base_dir);
  } catch (const ConfigError& e) {
    for (const ConfigOverride& o : overrides)
      if (e.key() == o.key || e.key().rfind(o.key + ".", 0) == 0 || e.key().rfind(o.key + "[", 0) == 0)
        throw ConfigError("--set " + o.key + "=" + o.value, 0, 0, e.key(),
                          std::string(e.what()).substr(std::string(e.what()).find(e.key() + ": ") + e.key().size() + 2));
    throw;
  }
}

HrtcConfig load_config(const std::filesystem::path& path, const std::vector<ConfigOverride>& overrides) {
  return parse_config(read_file(path), path.string(), path.parent_path(), overrides);
}

std::string load_netem_profile(const std::filesystem::path& path) {
  const std::string file = path.string();
  const YAML::Node root = parse_yaml(read_file(path), file);
  Map m(root, "", file);
  std::string netem;
  std::string description;
  m.string("description", description);
  m.string("netem", netem);
  m.done();
  if (netem.empty()) m.fail(root, "a profile needs a non-empty netem string", "netem");
  return netem;
}

}  // namespace telementor::hrtc
