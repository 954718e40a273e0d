#include "telementor/core/regular_file.hpp"
#include "telementor/hrtc/yaml_map.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "telementor/error.hpp"

namespace telementor::hrtc {

namespace {

std::string unit_suffix(const char* unit) { return unit[0] != '\0' ? std::string(" ") + unit : ""; }

std::string shortest(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

bool parse_int(const std::string& s, long long& v) {
  try {
    std::size_t used = 0;
    v = std::stoll(s, &used, 10);
    return used == s.size();
  } catch (...) {
    return false;
  }
}

int line_of(const YAML::Mark& m) { return m.is_null() ? 0 : m.line + 1; }
int column_of(const YAML::Mark& m) { return m.is_null() ? 0 : m.column + 1; }

std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

// yaml-cpp keeps both entries of a key given twice (a lookup finds the first): refuse them,
// naming both lines, before anyone reads the node.
void check_unique_keys(const YAML::Node& n, const std::string& path, const std::string& source) {
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) check_unique_keys(n[i], path + "[" + std::to_string(i) + "]", source);
    return;
  }
  if (!n.IsMap()) return;
  std::vector<std::pair<std::string, YAML::Mark>> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    const std::string key = it->first.IsScalar() ? it->first.Scalar() : "";
    const YAML::Mark mark = it->first.Mark();
    const auto first = std::find_if(seen.begin(), seen.end(), [&](const auto& s) { return s.first == key; });
    if (it->first.IsScalar() && first != seen.end())
      throw ConfigError(source, line_of(mark), column_of(mark), join(path, key),
                        "given twice, at lines " + std::to_string(line_of(first->second)) + " and " +
                            std::to_string(line_of(mark)));
    seen.emplace_back(key, mark);
    check_unique_keys(it->second, join(path, key), source);
  }
}

}  // namespace

YAML::Node parse_yaml(std::string_view text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    throw ConfigError(source, line_of(e.mark), column_of(e.mark), "", "not valid YAML: " + e.msg);
  }
  check_unique_keys(root, "", source);
  return root;
}

std::string read_text_file(const std::filesystem::path& path) {
  // A config is a few kB: 1 MiB is generous, and /dev/zero or a FIFO fails at once.
  std::string why;
  std::optional<std::string> text = core::read_regular_file(path, {.max_bytes = std::size_t{1} << 20}, why);
  if (!text) throw ConfigError(path.string(), 0, 0, "", why);
  return std::move(*text);
}

YamlMap::YamlMap(YAML::Node node, std::string path, std::string file)
    : node_(std::move(node)), path_(std::move(path)), file_(std::move(file)) {
  if (node_ && !node_.IsNull() && !node_.IsMap()) fail(node_, "expected a mapping (key: value lines)");
}

void YamlMap::fail(const YAML::Node& at, const std::string& problem, const std::string& key) const {
  const YAML::Mark m = at.Mark();
  throw ConfigError(file_, line_of(m), column_of(m), dotted(key), problem);
}

std::string YamlMap::dotted(const std::string& key) const { return key.empty() ? path_ : join(path_, key); }

YAML::Node YamlMap::find(const char* key) {
  known_.emplace_back(key);
  if (!node_ || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  for (auto it = node_.begin(); it != node_.end(); ++it)
    if (it->first.Scalar() == key) return it->second;
  return YAML::Node(YAML::NodeType::Undefined);
}

void YamlMap::number(const char* key, double& out, double lo, double hi, const char* unit) {
  YAML::Node n = find(key);
  if (!n) return;
  out = to_number(n, key, unit);
  if (!(out >= lo && out <= hi))
    fail(n, "must be in [" + shortest(lo) + ", " + shortest(hi) + "]" + unit_suffix(unit) + ", got " + n.Scalar(), key);
}

void YamlMap::positive(const char* key, double& out, double hi, const char* unit) {
  YAML::Node n = find(key);
  if (!n) return;
  out = to_number(n, key, unit);
  if (!(out > 0.0 && out <= hi))
    fail(n, "must be > 0 and <= " + shortest(hi) + unit_suffix(unit) + ", got " + n.Scalar(), key);
}

void YamlMap::integer(const char* key, int& out, int lo, int hi) {
  YAML::Node n = find(key);
  if (!n) return;
  long long v = 0;
  if (!n.IsScalar() || !parse_int(n.Scalar(), v)) fail(n, "expected an integer, got " + describe(n), key);
  if (v < lo || v > hi)
    fail(n, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + n.Scalar(), key);
  out = static_cast<int>(v);
}

void YamlMap::unsigned64(const char* key, std::uint64_t& out) {
  YAML::Node n = find(key);
  if (!n) return;
  long long v = 0;
  if (!n.IsScalar() || !parse_int(n.Scalar(), v) || v < 0)
    fail(n, "expected a non-negative integer, got " + describe(n), key);
  out = static_cast<std::uint64_t>(v);
}

void YamlMap::boolean(const char* key, bool& out) {
  YAML::Node n = find(key);
  if (!n) return;
  const std::string s = n.IsScalar() ? n.Scalar() : "";
  if (s == "true" || s == "yes" || s == "on") out = true;
  else if (s == "false" || s == "no" || s == "off") out = false;
  else fail(n, "expected true or false, got " + describe(n), key);
}

void YamlMap::string(const char* key, std::string& out) {
  YAML::Node n = find(key);
  if (!n) return;
  if (n.IsNull()) {
    out.clear();
    return;
  }
  if (!n.IsScalar()) fail(n, "expected a string, got " + describe(n), key);
  out = n.Scalar();
}

void YamlMap::vec3(const char* key, Eigen::Vector3d& out, double lo, double hi, const char* unit) {
  YAML::Node n = find(key);
  if (!n) return;
  out = to_vec3(n, key, lo, hi, unit);
}

Eigen::Vector3d YamlMap::to_vec3(const YAML::Node& n, const std::string& key, double lo, double hi, const char* unit) const {
  if (!n.IsSequence() || n.size() != 3)
    fail(n, std::string("expected a list of 3 numbers [x, y, z]") + unit_suffix(unit) + ", got " + describe(n), key);
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) {
    const int k = static_cast<int>(i);
    v[k] = to_number(n[i], key, unit);
    if (!(v[k] >= lo && v[k] <= hi))
      fail(n[i], "components must be in [" + shortest(lo) + ", " + shortest(hi) + "]" + unit_suffix(unit), key);
  }
  return v;
}

double YamlMap::to_number(const YAML::Node& n, const std::string& key, const char* unit) const {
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

YamlMap YamlMap::map(const char* key) {
  YAML::Node n = find(key);
  return YamlMap(n, dotted(key), file_);
}

void YamlMap::done() const {
  if (!node_ || !node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.Scalar();
    if (std::find(known_.begin(), known_.end(), k) == known_.end()) {
      std::string list;
      for (auto k2 = known_.begin(); k2 != known_.end(); ++k2)
        if (std::find(known_.begin(), k2, *k2) == k2) list += (list.empty() ? "" : ", ") + *k2;  // each once
      fail(it->first, "unknown key (expected one of: " + list + ")", k);
    }
  }
}

std::string YamlMap::describe(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list of " + std::to_string(n.size());
  if (n.IsMap()) return "a mapping";
  return "nothing";
}

std::vector<ConfigOverride> parse_overrides(const std::vector<std::string>& texts, std::string_view flag) {
  std::vector<ConfigOverride> out;
  out.reserve(texts.size());
  for (const std::string& s : texts) {
    const std::size_t eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw UsageError(std::string(flag) + " " + s + ": expected key=value, e.g. predictor.method=kf4");
    out.push_back({s.substr(0, eq), s.substr(eq + 1)});
  }
  return out;
}

void apply_config_overrides(YAML::Node root, const std::vector<ConfigOverride>& overrides) {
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
}

void rethrow_for_overrides(const ConfigError& e, const std::vector<ConfigOverride>& overrides) {
  for (const ConfigOverride& o : overrides)
    if (e.key() == o.key || e.key().rfind(o.key + ".", 0) == 0 || e.key().rfind(o.key + "[", 0) == 0)
      throw ConfigError("--set " + o.key + "=" + o.value, 0, 0, e.key(),
                        std::string(e.what()).substr(std::string(e.what()).find(e.key() + ": ") + e.key().size() + 2));
  throw e;
}

}  // namespace telementor::hrtc
