#pragma once
// The receive-side prediction methods by name: the one spelling every layer uses (configs,
// command lines, the VE channel's text commands, reports). The VE channel's wire enum
// (proto::VePredictor) converts to and from this one in ve_link/proto_convert.hpp only.
// Header-light on purpose (no Eigen), so the lower-level plain types can name a method.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace telementor::predictor {

/// Receive-side prediction methods (configurable, switchable at run time).
enum class Method : std::uint8_t {
  none,         ///< hold the last received position (the plain delayed signal)
  first_order,  ///< p + v·τ with the received velocity
  kf4,          ///< x(n+N) = A(N·T)·x(n), the 4-state jerk model (Eq. 3.48)
  adaptive,     ///< kf4, switched to p + α·τ·v_LS near fast turns (Eq. 3.49–3.50)
  auto_select,  ///< per axis the method (or blend) with the lowest recent error (method_selector.hpp)
};

/// Every method, in the order of the enum (the order SIGUSR1 cycles through them).
inline constexpr std::array<Method, 5> kMethods{Method::none, Method::first_order, Method::kf4, Method::adaptive,
                                                Method::auto_select};

/// "none", "first-order", "kf4", "adaptive", "auto".
[[nodiscard]] std::string_view to_string(Method m) noexcept;
/// Inverse of to_string (exact, case-sensitive); nullopt for anything else.
[[nodiscard]] std::optional<Method> parse_method(std::string_view text) noexcept;
/// Every method's name joined by `separator`, the last two by `last_separator` when given:
/// "none, first-order, kf4, adaptive, auto", or with (", ", " or ") "none, first-order, kf4,
/// adaptive or auto" (for help texts and error messages). Not real-time code (allocates).
[[nodiscard]] std::string method_names(std::string_view separator = ", ", std::string_view last_separator = {});
/// The method after `m` in kMethods, wrapping around (auto → none).
[[nodiscard]] Method next_method(Method m) noexcept;

}  // namespace telementor::predictor
