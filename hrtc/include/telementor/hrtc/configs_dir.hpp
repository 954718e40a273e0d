#pragma once
// Where the shipped configurations (mentor.yaml, trainee.yaml, netem/, dds_profile.xml) are,
// so hrtc and `telementor pair` work from any directory. Setup code.

#include <filesystem>
#include <optional>

namespace telementor::hrtc {

/// The first directory holding mentor.yaml of: $TELEMENTOR_CONFIGS; the install layout beside
/// the running binary (<prefix>/bin/x → <prefix>/share/telementor/configs); the source tree
/// this binary was built from; ./configs. Nothing when none has it.
[[nodiscard]] std::optional<std::filesystem::path> find_configs_dir();

}  // namespace telementor::hrtc
