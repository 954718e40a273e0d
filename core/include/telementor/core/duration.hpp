#pragma once
// The one way telementor reads a duration from text: command-line flags, netem strings and
// any other text a user types.
//
// The rule: a duration is a decimal number followed by its unit, "50ms", "1.5s", "250us",
// "2min". A number without a unit is refused: some tools would read "80" as seconds and
// others as milliseconds, and a session run with the wrong one looks fine and is wrong.
// Config files say the unit in the key instead (`preset_max_delay_ms: 80`).
//
// Units: ns, us (also µs), ms, s, min, h, and tc-netem's long forms nsec(s), usec(s),
// msec(s), sec(s). The value is exact to the nanosecond (decimal arithmetic, no binary
// rounding), so "0.1s" is exactly 100 000 000 ns. No exponents, no "inf" or "nan".

#include <optional>
#include <string>
#include <string_view>

#include "telementor/core/clock.hpp"

namespace telementor::core {

/// What a caller accepts besides a positive duration.
struct DurationRule {
  bool allow_zero = true;      ///< "0s"
  bool allow_negative = false; ///< "-1s" (a clock step, say)
};

/// The accepted forms, for error messages: "a number with a unit, such as 50ms, 1.5s, 250us or 2min".
[[nodiscard]] std::string_view duration_forms() noexcept;

/// Parses `text` by the rule above. On failure returns nullopt and, if `why` is given, sets
/// it to what is wrong ("'80' has no unit", "must be > 0", ...), without the flag's name.
/// Not real-time code (may allocate the message).
[[nodiscard]] std::optional<Nanos> parse_duration(std::string_view text, DurationRule rule = {},
                                                  std::string* why = nullptr);

/// Shortest exact text that parse_duration() reads back as `d`: "50ms", "1.5s", "250us", "7ns".
[[nodiscard]] std::string format_duration(Nanos d);

}  // namespace telementor::core
