#pragma once
// Who a process is in a telementoring session: one spelling for the haptic link, the site
// configs, the VE channel and the VE stations. The numbers are the wire values of both
// protocols (haptic.proto Role, ve.proto VeRole), so a conversion is a checked cast.

#include <cstdint>
#include <optional>
#include <string_view>

namespace telementor::core {

enum class Role : std::uint8_t {
  unspecified = 0,  ///< not set (a wire default, never a valid site)
  mentor = 1,       ///< the expert whose motion guides
  trainee = 2,      ///< the learner who is guided
  observer = 3,     ///< a VE station that only watches (no HRTC, no commands)
};

/// "unspecified", "mentor", "trainee", "observer".
[[nodiscard]] std::string_view to_string(Role r) noexcept;
/// "mentor", "trainee" or "observer"; nullopt for anything else (including "unspecified").
[[nodiscard]] std::optional<Role> parse_role(std::string_view text) noexcept;
/// The other site of the pair (mentor <-> trainee); unspecified for the others.
[[nodiscard]] constexpr Role peer_of(Role r) noexcept {
  return r == Role::mentor ? Role::trainee : (r == Role::trainee ? Role::mentor : Role::unspecified);
}

}  // namespace telementor::core
