// The shared enums of core/: role.hpp and link_state.hpp.
#include "telementor/core/link_state.hpp"
#include "telementor/core/role.hpp"

namespace telementor::core {

std::string_view to_string(Role r) noexcept {
  switch (r) {
    case Role::mentor: return "mentor";
    case Role::trainee: return "trainee";
    case Role::observer: return "observer";
    case Role::unspecified: break;
  }
  return "unspecified";
}

std::optional<Role> parse_role(std::string_view text) noexcept {
  for (Role r : {Role::mentor, Role::trainee, Role::observer})
    if (to_string(r) == text) return r;
  return std::nullopt;
}

std::string_view to_string(LinkState s) noexcept {
  switch (s) {
    case LinkState::handshaking: return "handshaking";
    case LinkState::up: return "up";
    case LinkState::down: break;
  }
  return "down";
}

}  // namespace telementor::core
