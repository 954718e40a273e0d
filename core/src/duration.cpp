#include "telementor/core/duration.hpp"

#include <array>
#include <cstdint>
#include <limits>
#include <utility>

namespace telementor::core {

namespace {

struct Unit {
  std::string_view name;
  std::int64_t ns;
};
constexpr std::array<Unit, 18> kUnits{{
    {"ns", 1},          {"nsec", 1},          {"nsecs", 1},
    {"us", 1'000},      {"\xC2\xB5s", 1'000}, {"usec", 1'000},         {"usecs", 1'000},
    {"ms", 1'000'000},  {"msec", 1'000'000},  {"msecs", 1'000'000},
    {"s", 1'000'000'000}, {"sec", 1'000'000'000}, {"secs", 1'000'000'000},
    {"min", 60'000'000'000}, {"mins", 60'000'000'000},
    {"h", 3'600'000'000'000}, {"hr", 3'600'000'000'000}, {"hrs", 3'600'000'000'000},
}};

// A generous bound that keeps every product below 2^63 ns (292 years).
constexpr std::int64_t kMaxNs = std::int64_t{100} * 365 * 24 * 3'600'000'000'000;

bool fail(std::string* why, std::string text) {
  if (why != nullptr) *why = std::move(text);
  return false;
}

// Decimal "[digits][.digits]" times `scale` ns, rounded to the nearest ns, exactly.
bool scaled(std::string_view number, std::int64_t scale, std::int64_t& out) {
  __extension__ using u128 = unsigned __int128;  // 30 digits times 3.6e12 needs more than 64 bits
  u128 mantissa = 0;
  int frac_digits = 0, digits = 0;
  bool dot = false;
  for (char c : number) {
    if (c == '.') {
      if (dot) return false;
      dot = true;
      continue;
    }
    if (c < '0' || c > '9') return false;
    if (digits >= 30) return false;  // far beyond any representable duration
    mantissa = mantissa * 10 + static_cast<unsigned>(c - '0');
    ++digits;
    if (dot) ++frac_digits;
  }
  if (digits == 0) return false;
  u128 pow10 = 1;
  for (int i = 0; i < frac_digits; ++i) pow10 *= 10;
  const u128 value = (mantissa * static_cast<u128>(scale) + pow10 / 2) / pow10;
  if (value > static_cast<u128>(kMaxNs)) return false;
  out = static_cast<std::int64_t>(value);
  return true;
}

}  // namespace

std::string_view duration_forms() noexcept { return "a number with a unit, such as 50ms, 1.5s, 250us or 2min"; }

std::optional<Nanos> parse_duration(std::string_view text, DurationRule rule, std::string* why) {
  // append, not a chain of operator+: GCC 12 at -O3 warns (-Wrestrict) on the chain.
  std::string quoted = "'";
  quoted.append(text).append("'");
  std::string_view t = text;
  bool negative = false;
  if (!t.empty() && (t.front() == '-' || t.front() == '+')) {
    negative = t.front() == '-';
    t.remove_prefix(1);
  }
  std::size_t unit_at = 0;
  while (unit_at < t.size() && ((t[unit_at] >= '0' && t[unit_at] <= '9') || t[unit_at] == '.')) ++unit_at;
  const std::string_view number = t.substr(0, unit_at), unit = t.substr(unit_at);
  if (number.empty()) {
    fail(why, "expected " + std::string(duration_forms()) + ", got " + quoted);
    return std::nullopt;
  }
  if (unit.empty()) {
    fail(why, quoted + " has no unit: write " + std::string(duration_forms()) +
                  " (a bare number would be seconds to one tool and milliseconds to another)");
    return std::nullopt;
  }
  std::int64_t scale = 0;
  for (const Unit& u : kUnits)
    if (u.name == unit) scale = u.ns;
  if (scale == 0) {
    fail(why, "unknown unit '" + std::string(unit) + "' in " + quoted + ": use ns, us, ms, s, min or h");
    return std::nullopt;
  }
  std::int64_t ns = 0;
  if (!scaled(number, scale, ns)) {
    fail(why, "expected " + std::string(duration_forms()) + ", got " + quoted + " (at most 100 years)");
    return std::nullopt;
  }
  if (negative && ns != 0 && !rule.allow_negative) {
    fail(why, "must not be negative, got " + quoted);
    return std::nullopt;
  }
  if (ns == 0 && !rule.allow_zero) {
    fail(why, "must be greater than zero, got " + quoted);
    return std::nullopt;
  }
  return Nanos{negative ? -ns : ns};
}

std::string format_duration(Nanos d) {
  const std::int64_t ns = d.count();
  const std::string sign = ns < 0 ? "-" : "";
  // |INT64_MIN| does not fit: such values are not produced by parse_duration anyway.
  const std::uint64_t m = ns < 0 ? static_cast<std::uint64_t>(-(ns + 1)) + 1 : static_cast<std::uint64_t>(ns);
  constexpr std::array<std::pair<std::uint64_t, const char*>, 3> kSteps{{{1'000'000'000, "s"}, {1'000'000, "ms"}, {1'000, "us"}}};
  for (const auto& [scale, name] : kSteps) {
    if (m >= scale) {
      // Largest unit with at most three decimals left over, written without trailing zeros.
      if (m % (scale / 1000) != 0) continue;
      std::string frac = std::to_string(m % scale / (scale / 1000));
      if (frac.size() < 3) frac = std::string(3 - frac.size(), '0').append(frac);
      while (!frac.empty() && frac.back() == '0') frac.pop_back();
      std::string out = sign;
      out.append(std::to_string(m / scale));
      if (!frac.empty()) out.append(".").append(frac);
      return out.append(name);
    }
  }
  std::string out = sign;
  return out.append(std::to_string(m)).append(m == 0 ? "s" : "ns");
}

}  // namespace telementor::core
