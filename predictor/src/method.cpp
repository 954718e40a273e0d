#include "telementor/predictor/method.hpp"

namespace telementor::predictor {

std::string_view to_string(Method m) noexcept {
  switch (m) {
    case Method::none: return "none";
    case Method::first_order: return "first-order";
    case Method::kf4: return "kf4";
    case Method::adaptive: return "adaptive";
    case Method::auto_select: return "auto";
  }
  return "unknown";
}

std::optional<Method> parse_method(std::string_view text) noexcept {
  for (const Method m : kMethods)
    if (text == to_string(m)) return m;
  return std::nullopt;
}

std::string method_names(std::string_view separator, std::string_view last_separator) {
  std::string out;
  for (std::size_t i = 0; i < kMethods.size(); ++i) {
    if (i > 0) out.append(i + 1 == kMethods.size() && !last_separator.empty() ? last_separator : separator);
    out.append(to_string(kMethods[i]));
  }
  return out;
}

Method next_method(Method m) noexcept {
  for (std::size_t i = 0; i < kMethods.size(); ++i)
    if (kMethods[i] == m) return kMethods[(i + 1) % kMethods.size()];
  return Method::none;
}

}  // namespace telementor::predictor
