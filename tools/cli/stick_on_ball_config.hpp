#pragma once
// configs/stick_on_ball.yaml: the scene, the device, the compensations, the simulated users,
// the study and the identification (Chapter 4), read with hrtc's YamlMap (file:line:key
// errors) and `--set key=value` overrides. Not real-time code.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "telementor/hrtc/yaml_map.hpp"
#include "telementor/rendering/identification.hpp"
#include "telementor/rendering/study.hpp"

namespace telementor::cli {

/// The identification run of `telementor identify`.
struct IdentifyConfig {
  rendering::JointSimulation joint;  ///< truth set per joint from joint1/joint2
  rendering::JointParams joint1 = rendering::table_4_2_joint(1);
  rendering::JointParams joint2 = rendering::table_4_2_joint(2);
  double settle_s = 10.0;
  rendering::GravitySimulation gravity;
  double arm_m = 0.2;
  std::uint64_t seed = 1;
};

struct StickOnBallConfig {
  std::string source;
  rendering::StudyConfig study;
  IdentifyConfig identify;
};

/// Reads `path` (empty: the built-in defaults, i.e. the thesis' values) with overrides.
/// Throws ConfigError at file:line:column: key.
[[nodiscard]] StickOnBallConfig load_stick_on_ball(const std::filesystem::path& path,
                                                   const std::vector<hrtc::ConfigOverride>& overrides);

}  // namespace telementor::cli
