#pragma once
// Reading a YAML configuration into plain structs, one mapping at a time, with every error a
// telementor::ConfigError at file:line:column and dotted key (the site config uses it; any
// other config, e.g. a rendering config, can). Each reader records the keys it asks for, so
// done() refuses any other key; a key given twice in one mapping is refused when the text is
// parsed (yaml-cpp alone would silently keep one of them). Only yaml-cpp, Eigen (vec3) and
// telementor/error.hpp: movable to a lower layer when another component needs it. Not
// real-time code.

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "telementor/error.hpp"

namespace telementor::hrtc {

/// A command-line override of one key: `key` dotted ("network.peer"), `value` YAML
/// ("127.0.0.1:5000", "50", "true", "[1, 2, 3]"). Validated like the file; an error in it
/// names "--set key=value" instead of a file line.
struct ConfigOverride {
  std::string key;
  std::string value;
};

/// The "key=value" texts of a repeatable `flag` (--set, --mentor-set, ...) as overrides: the
/// one parser of them for every program. Throws UsageError "FLAG TEXT: expected key=value"
/// for a text without '=' or with an empty key; the value is checked when it is applied.
[[nodiscard]] std::vector<ConfigOverride> parse_overrides(const std::vector<std::string>& texts,
                                                          std::string_view flag = "--set");

/// Applies `--set key=value` overrides to a parsed config tree (creating sections as needed);
/// used by every config reader with --set (the site config, configs/stick_on_ball.yaml).
/// Throws ConfigError naming the --set.
void apply_config_overrides(YAML::Node root, const std::vector<ConfigOverride>& overrides);
/// Rethrows `e`, as a "--set key=value" error when its key is one an override set.
[[noreturn]] void rethrow_for_overrides(const ConfigError& e, const std::vector<ConfigOverride>& overrides);

/// Parses YAML text; `source` names it in errors. Throws ConfigError for invalid YAML and for a
/// key given twice in one mapping ("<source>:<line>:<column>: servo.rate_hz: given twice, at
/// lines 2 and 5"; the position is the second one).
[[nodiscard]] YAML::Node parse_yaml(std::string_view text, const std::string& source);
/// A file's bytes; throws ConfigError naming it when it cannot be opened.
[[nodiscard]] std::string read_text_file(const std::filesystem::path& path);

/// One YAML mapping being read (a null or missing node reads as an empty mapping, so every
/// key is optional and the caller's defaults stay).
class YamlMap {
 public:
  /// `path` is the mapping's dotted key ("" at the top), `file` the source named in errors.
  YamlMap(YAML::Node node, std::string path, std::string file);

  /// Throws ConfigError at `at`'s position: "<file>:<line>:<col>: <path.key>: <problem>".
  [[noreturn]] void fail(const YAML::Node& at, const std::string& problem, const std::string& key = "") const;
  /// `key` below this mapping's path ("servo" + "rate_hz" -> "servo.rate_hz").
  [[nodiscard]] std::string dotted(const std::string& key) const;
  [[nodiscard]] const std::string& file() const noexcept { return file_; }

  /// The value under `key`, or an undefined node; `key` is known from now on.
  YAML::Node find(const char* key);

  // Each reader leaves `out` alone when the key is absent and throws ConfigError when it is
  // there but wrong (type, range, choice), naming the key and what was expected.
  void number(const char* key, double& out, double lo, double hi, const char* unit = "");
  /// A number in (0, hi].
  void positive(const char* key, double& out, double hi, const char* unit = "");
  void integer(const char* key, int& out, int lo, int hi);
  void unsigned64(const char* key, std::uint64_t& out);
  /// true/yes/on or false/no/off.
  void boolean(const char* key, bool& out);
  /// A scalar; null reads as "".
  void string(const char* key, std::string& out);
  /// One of the listed names.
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
  /// A scalar named by `parse` (text -> std::optional<E>); `expected` lists the names.
  template <class E, class Parse>
  void named(const char* key, E& out, Parse parse, const std::string& expected) {
    YAML::Node n = find(key);
    if (!n) return;
    const std::optional<E> v = n.IsScalar() ? parse(n.Scalar()) : std::nullopt;
    if (!v) fail(n, "expected one of " + expected + ", got " + describe(n), key);
    out = *v;
  }
  /// [x, y, z], each in [lo, hi].
  void vec3(const char* key, Eigen::Vector3d& out, double lo, double hi, const char* unit = "");
  /// A node that must be [x, y, z] (e.g. an element of a list of points); `key` for errors.
  [[nodiscard]] Eigen::Vector3d to_vec3(const YAML::Node& n, const std::string& key, double lo, double hi,
                                        const char* unit) const;
  /// A finite number (no range).
  [[nodiscard]] double to_number(const YAML::Node& n, const std::string& key, const char* unit) const;
  /// The mapping under `key`, to read next.
  [[nodiscard]] YamlMap map(const char* key);

  /// Every key present must have been asked for (find or a reader); else ConfigError listing
  /// the known ones.
  void done() const;

  /// "'text'", "a list of 2", "a mapping", "nothing": what a node is, for error messages.
  [[nodiscard]] static std::string describe(const YAML::Node& n);

 private:
  YAML::Node node_;
  std::string path_;
  std::string file_;
  std::vector<std::string> known_;
};

}  // namespace telementor::hrtc
