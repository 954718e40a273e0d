#pragma once
// Values typed on the command line, each by the project's one rule for it.

#include <optional>
#include <string>
#include <string_view>

#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"

namespace telementor::cli {

/// A duration flag by the one rule (core/duration.hpp: a unit is required). A bad one is a
/// UsageError "FLAG: why", where `why` quotes what was typed.
[[nodiscard]] inline core::Nanos duration_flag(std::string_view flag, std::string_view text, core::DurationRule rule = {}) {
  std::string why;
  const std::optional<core::Nanos> d = core::parse_duration(text, rule, &why);
  if (!d) throw UsageError(std::string(flag) + ": " + why);
  return *d;
}

}  // namespace telementor::cli
