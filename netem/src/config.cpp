#include "telementor/core/regular_file.hpp"
#include <sstream>
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"
#include "telementor/netem/config.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>

namespace telementor::netem {

namespace {

__extension__ using u128 = unsigned __int128;

struct Token {
  std::string_view text;
  std::size_t offset = 0;  // characters from the start of the profile
  std::size_t number = 0;  // 1-based token number
};

std::vector<Token> tokenize(std::string_view text) {
  std::vector<Token> tokens;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    const std::size_t start = i;
    while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i > start) tokens.push_back({text.substr(start, i - start), start, tokens.size() + 1});
  }
  return tokens;
}

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

// Parses [digits][.digits] exactly and returns value * scale, rounded to the nearest integer.
// Returns false on anything else (sign, exponent, empty, too many digits).
bool parse_scaled_decimal(std::string_view s, std::uint64_t scale, std::uint64_t& out) {
  u128 mantissa = 0;
  int frac_digits = 0;
  int digits = 0;
  bool dot = false;
  for (char c : s) {
    if (c == '.') {
      if (dot) return false;
      dot = true;
      continue;
    }
    if (c < '0' || c > '9') return false;
    if (++digits > 25) return false;  // 10^25 x 10^9 (the largest scale) still fits in 128 bits
    mantissa = mantissa * 10 + static_cast<unsigned>(c - '0');
    if (dot) ++frac_digits;
  }
  if (digits == 0) return false;
  u128 pow10 = 1;
  for (int i = 0; i < frac_digits; ++i) pow10 *= 10;
  const u128 value = (mantissa * scale + pow10 / 2) / pow10;
  if (value > std::numeric_limits<std::int64_t>::max()) return false;
  out = static_cast<std::uint64_t>(value);
  return true;
}

// "12.5ms" -> {"12.5", "ms"}: the leading digits and dots, then the rest.
std::pair<std::string_view, std::string_view> split_number_unit(std::string_view s) {
  std::size_t unit_at = 0;
  while (unit_at < s.size() && (std::isdigit(static_cast<unsigned char>(s[unit_at])) || s[unit_at] == '.')) ++unit_at;
  return {s.substr(0, unit_at), s.substr(unit_at)};
}

bool starts_with_digit(std::string_view s) { return !s.empty() && std::isdigit(static_cast<unsigned char>(s[0])); }

// Shortest fixed-notation text that parses back to exactly `v` (no exponent: tc has none).
std::string format_double(double v) {
  std::array<char, 400> buf{};
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::fixed);
  (void)ec;  // 400 characters hold any double in [0, 100]
  return std::string(buf.data(), end);
}

// Percent text <-> fraction by moving the decimal point in the text, not by dividing by
// 100 in binary: the fraction is then the correctly rounded value of the decimal, and
// every double survives to_string() -> parse() unchanged.
std::string shift_point(std::string_view number, int places) {
  std::string digits;
  std::size_t point = number.find('.');
  if (point == std::string_view::npos) point = number.size();
  digits.append(number.substr(0, point));
  if (point < number.size()) digits.append(number.substr(point + 1));
  auto int_len = static_cast<std::ptrdiff_t>(point) + places;
  if (int_len <= 0) {
    digits.insert(0, static_cast<std::size_t>(1 - int_len), '0');
    int_len = 1;
  }
  if (static_cast<std::size_t>(int_len) > digits.size()) digits.append(static_cast<std::size_t>(int_len) - digits.size(), '0');
  std::string int_part = digits.substr(0, static_cast<std::size_t>(int_len));
  std::string frac_part = digits.substr(static_cast<std::size_t>(int_len));
  int_part.erase(0, std::min(int_part.find_first_not_of('0'), int_part.size() - 1));
  while (!frac_part.empty() && frac_part.back() == '0') frac_part.pop_back();
  return frac_part.empty() ? int_part : int_part + "." + frac_part;
}

double parse_percent_text(std::string_view s, bool& ok) {
  ok = false;
  if (!s.empty() && s.back() == '%') s.remove_suffix(1);
  if (s.empty() || s.find_first_not_of("0123456789.") != std::string_view::npos || s.find('.') != s.rfind('.') ||
      s == ".") {
    return 0;
  }
  const std::string fraction_text = shift_point(s, -2);
  double v = 0;
  const auto [end, ec] = std::from_chars(fraction_text.data(), fraction_text.data() + fraction_text.size(), v,
                                         std::chars_format::fixed);
  if (ec != std::errc{} || end != fraction_text.data() + fraction_text.size() || !(v >= 0.0 && v <= 1.0)) return 0;
  ok = true;
  return v;
}

std::string format_percent(double fraction) { return shift_point(format_double(fraction), 2) + "%"; }

std::string format_time(core::Nanos t) {
  const std::int64_t ns = t.count();
  if (ns != 0 && ns % 1'000'000'000 == 0) return std::to_string(ns / 1'000'000'000) + "s";
  if (ns % 1'000'000 == 0) return std::to_string(ns / 1'000'000) + "ms";
  if (ns % 1'000 == 0) return std::to_string(ns / 1'000) + "us";
  return std::to_string(ns) + "ns";
}

std::string format_rate(std::uint64_t bytes_per_s) {
  const u128 bits = static_cast<u128>(bytes_per_s) * 8;
  auto text = [](u128 v) {
    std::string s;
    do {
      s.insert(s.begin(), static_cast<char>('0' + static_cast<int>(v % 10)));
      v /= 10;
    } while (v != 0);
    return s;
  };
  constexpr std::array<std::pair<std::uint64_t, const char*>, 4> units{
      {{1'000'000'000'000ULL, "tbit"}, {1'000'000'000ULL, "gbit"}, {1'000'000ULL, "mbit"}, {1'000ULL, "kbit"}}};
  for (const auto& [scale, name] : units) {
    if (bits % scale == 0) return text(bits / scale) + name;
  }
  return text(bits) + "bit";
}

const char* distribution_name(Distribution d) {
  switch (d) {
    case Distribution::uniform: return "uniform";
    case Distribution::normal: return "normal";
    case Distribution::pareto: return "pareto";
    case Distribution::paretonormal: return "paretonormal";
    case Distribution::file: return "file";
  }
  return "uniform";
}

// The parser: a cursor over tokens with error reporting that names the token.
class Parser {
 public:
  Parser(std::string_view text, std::filesystem::path base_dir)
      : text_(text), tokens_(tokenize(text)), base_dir_(std::move(base_dir)) {}

  NetemConfig run() {
    NetemConfig c;
    bool distribution_given = false;
    bool gap_given = false;
    std::set<std::string> seen;
    while (i_ < tokens_.size()) {
      const Token kw = tokens_[i_++];
      std::string key(kw.text);
      if (key == "latency") key = "delay";
      if (key == "drop") key = "loss";
      if (!seen.insert(key).second) fail(kw, "each option at most once ('" + key + "' was already given)");
      if (key == "limit") {
        const Token t = next(kw, "a packet count");
        std::uint64_t v = 0;
        if (!parse_scaled_decimal(t.text, 1, v) || t.text.find('.') != std::string_view::npos || v == 0 ||
            v > std::numeric_limits<std::uint32_t>::max()) {
          fail(t, "a packet count 1..4294967295 after 'limit'");
        }
        c.limit = static_cast<std::uint32_t>(v);
      } else if (key == "delay") {
        c.delay = time(next(kw, "a time such as 50ms"), "delay");
        if (next_is_number()) {
          c.jitter = time(tokens_[i_++], "jitter");
          if (next_is_number()) c.delay_correlation = percent(tokens_[i_++], "delay correlation");
        }
      } else if (key == "distribution") {
        const Token t = next(kw, "uniform, normal, pareto or paretonormal");
        if (t.text == "uniform") c.distribution = Distribution::uniform;
        else if (t.text == "normal") c.distribution = Distribution::normal;
        else if (t.text == "pareto") c.distribution = Distribution::pareto;
        else if (t.text == "paretonormal") c.distribution = Distribution::paretonormal;
        else if (t.text.ends_with(".dist") || t.text.find('/') != std::string_view::npos) {
          DistributionFile file{std::string(t.text), {}};
          try {
            file.table = load_distribution_file(resolve(file.path));
          } catch (const InvalidArgument& e) {
            fail(t, std::string("a readable iproute2 .dist table: ") + e.what());
          }
          c.distribution = Distribution::file;
          c.distribution_file = std::move(file);
        } else {
          fail(t, "uniform, normal, pareto, paretonormal or an iproute2 table FILE.dist");
        }
        distribution_given = true;
      } else if (key == "loss") {
        parse_loss(kw, c.loss);
      } else if (key == "duplicate") {
        c.duplicate = percent(next(kw, "a percentage"), "duplicate");
        if (next_is_number()) c.duplicate_correlation = percent(tokens_[i_++], "duplicate correlation");
      } else if (key == "corrupt") {
        c.corrupt = percent(next(kw, "a percentage"), "corrupt");
        if (next_is_number()) c.corrupt_correlation = percent(tokens_[i_++], "corrupt correlation");
      } else if (key == "reorder") {
        c.reorder = percent(next(kw, "a percentage"), "reorder");
        if (next_is_number()) c.reorder_correlation = percent(tokens_[i_++], "reorder correlation");
      } else if (key == "gap") {
        const Token t = next(kw, "a packet distance");
        std::uint64_t v = 0;
        if (!parse_scaled_decimal(t.text, 1, v) || t.text.find('.') != std::string_view::npos ||
            v > std::numeric_limits<std::uint32_t>::max()) {
          fail(t, "a packet distance 0..4294967295 after 'gap'");
        }
        c.gap = static_cast<std::uint32_t>(v);
        gap_given = true;
      } else if (key == "rate") {
        parse_rate(kw, c);
      } else if (key == "noreorder") {
        c.no_reorder = true;
      } else if (key == "trace") {
        const Token t = next(kw, "a CSV file name");
        TraceConfig trace;
        trace.path = std::string(t.text);
        if (i_ < tokens_.size() && (tokens_[i_].text == "repeat" || tokens_[i_].text == "once")) {
          trace.repeat = tokens_[i_++].text == "repeat";
        }
        try {
          trace.entries = load_trace_csv(resolve(trace.path));
        } catch (const InvalidArgument& e) {
          fail(t, std::string("a readable trace CSV: ") + e.what());
        }
        c.trace = std::move(trace);
      } else if (key == "blackout") {
        BlackoutConfig b;
        b.from = time(next(kw, "the blackout's start, a time such as 3s"), "blackout start");
        b.duration = time(next(kw, "the blackout's length, a time such as 5s"), "blackout length");
        c.blackout = b;
      } else if (key == "slot" || key == "ecn" || key == "seed") {
        fail(kw, "a supported option ('" + key +
                     "' is not emulated; the seed is NetemTransport's constructor argument)");
      } else {
        fail(kw,
             "an option: limit, delay, distribution, loss, duplicate, corrupt, reorder, gap, rate, noreorder, "
             "trace or blackout");
      }
    }
    // Cross-field rules that tc enforces at parse time and that need token positions.
    if (distribution_given && (c.delay.count() == 0 || c.jitter.count() == 0)) {
      fail_whole("'distribution' needs a delay and a jitter ('delay TIME JITTER distribution ...'), as in tc");
    }
    if (c.reorder > 0.0) {
      if (c.gap == 0) c.gap = 1;  // iproute2: reorder without gap means every packet is a candidate
    } else if (gap_given && c.gap > 0) {
      fail_whole("'gap' needs a reorder probability ('reorder PERCENT gap N'), as in tc");
    }
    try {
      c.validate();
    } catch (const InvalidArgument& e) {
      fail_whole(e.what());
    }
    return c;
  }

 private:
  std::filesystem::path resolve(const std::string& name) const {
    std::filesystem::path file(name);
    if (file.is_relative() && !base_dir_.empty()) file = base_dir_ / file;
    return file;
  }

  [[noreturn]] void fail(const Token& t, const std::string& expected) const {
    throw InvalidArgument("netem profile '" + std::string(text_) + "': token " + std::to_string(t.number) +
                                " ('" + std::string(t.text) + "') at character " + std::to_string(t.offset) +
                                ": expected " + expected);
  }
  [[noreturn]] void fail_whole(const std::string& why) const {
    throw InvalidArgument("netem profile '" + std::string(text_) + "': " + why);
  }

  Token next(const Token& after, const std::string& expected) {
    if (i_ >= tokens_.size()) {
      throw InvalidArgument("netem profile '" + std::string(text_) + "': token " +
                                  std::to_string(after.number + 1) + " (end of text, after '" +
                                  std::string(after.text) + "' at character " + std::to_string(after.offset) +
                                  "): expected " + expected);
    }
    return tokens_[i_++];
  }

  // tc's NEXT_IS_NUMBER(): an optional positional argument is present if it starts with a digit.
  bool next_is_number() const { return i_ < tokens_.size() && starts_with_digit(tokens_[i_].text); }
  bool next_is_signed_number() const {
    return i_ < tokens_.size() && (starts_with_digit(tokens_[i_].text) || tokens_[i_].text.starts_with('-'));
  }

  // tc's times, read by the project's one duration rule (core/duration.hpp): a unit is
  // required, since a bare number means different things to different tools.
  core::Nanos time(const Token& t, const char* what) const {
    std::string why;
    const std::optional<core::Nanos> d = core::parse_duration(t.text, {}, &why);
    if (!d) fail(t, std::string("a time for the ") + what + ": " + why);
    return *d;
  }

  double percent(const Token& t, const char* what) const {
    bool ok = false;
    const double v = parse_percent_text(t.text, ok);
    if (!ok) fail(t, std::string("a percentage 0..100 for the ") + what + " (e.g. 5% or 5)");
    return v;
  }

  // tc's positional optional percentages: each is taken while the next token is a number.
  void optional_percents(std::initializer_list<std::pair<double*, const char*>> fields) {
    for (const auto& [field, name] : fields) {
      if (!next_is_number()) return;
      *field = percent(tokens_[i_++], name);
    }
  }

  void parse_loss(const Token& kw, LossConfig& loss) {
    const Token t = next(kw, "random, state, gemodel or a percentage");
    if (starts_with_digit(t.text) || t.text == "random") {
      const Token p = starts_with_digit(t.text) ? t : next(t, "a loss percentage");
      loss.model = LossModel::random;
      loss.probability = percent(p, "loss probability");
      if (next_is_number()) loss.correlation = percent(tokens_[i_++], "loss correlation");
    } else if (t.text == "state") {
      loss.model = LossModel::state;
      loss.p13 = percent(next(t, "p13, a percentage"), "state p13");
      // iproute2 defaults for the parameters left out.
      loss.p31 = 1.0 - loss.p13;
      loss.p32 = 0.0;
      loss.p23 = 1.0;
      loss.p14 = 0.0;
      optional_percents({{&loss.p31, "state p31"}, {&loss.p32, "state p32"}, {&loss.p23, "state p23"},
                         {&loss.p14, "state p14"}});
    } else if (t.text == "gemodel") {
      loss.model = LossModel::gemodel;
      loss.p = percent(next(t, "p, a percentage"), "gemodel p");
      loss.r = 1.0 - loss.p;
      loss.one_minus_h = 1.0;
      loss.one_minus_k = 0.0;
      optional_percents({{&loss.r, "gemodel r"}, {&loss.one_minus_h, "gemodel 1-h"}, {&loss.one_minus_k, "gemodel 1-k"}});
    } else {
      fail(t, "random, state, gemodel or a percentage after 'loss'");
    }
  }

  void parse_rate(const Token& kw, NetemConfig& c) {
    const Token t = next(kw, "a rate such as 10mbit");
    const auto [number, unit] = split_number_unit(t.text);
    struct Suffix {
      const char* name;
      double bits;
    };
    static constexpr Suffix suffixes[] = {
        {"bit", 1.}, {"kibit", 1024.}, {"kbit", 1000.}, {"mibit", 1024. * 1024.}, {"mbit", 1e6},
        {"gibit", 1024. * 1024. * 1024.}, {"gbit", 1e9}, {"tibit", 1024. * 1024. * 1024. * 1024.},
        {"tbit", 1e12}, {"bps", 8.}, {"kibps", 8. * 1024.}, {"kbps", 8000.}, {"mibps", 8. * 1024. * 1024.},
        {"mbps", 8e6}, {"gibps", 8. * 1024. * 1024. * 1024.}, {"gbps", 8e9},
        {"tibps", 8. * 1024. * 1024. * 1024. * 1024.}, {"tbps", 8e12}};
    double scale = unit.empty() ? 1.0 : 0.0;
    for (const Suffix& suf : suffixes) {
      if (iequals(unit, suf.name)) scale = suf.bits;
    }
    double v = 0;
    const auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), v, std::chars_format::fixed);
    const double bytes = v * scale / 8.0;
    if (number.empty() || ec != std::errc{} || end != number.data() + number.size() || scale == 0.0 ||
        !(bytes >= 1.0) || bytes > 1.8e19) {
      fail(t, "a rate of at least 8bit with a unit bit, kbit, mbit, gbit, tbit, kibit..., bps (bytes/s), kbps, "
              "mbps... (e.g. 10mbit)");
    }
    c.rate_bytes_per_s = static_cast<std::uint64_t>(bytes);  // tc truncates to whole bytes/s
    auto integer = [this](const Token& tok, bool allow_negative, const char* what) -> std::int64_t {
      std::int64_t x = 0;
      const auto [e, err] = std::from_chars(tok.text.data(), tok.text.data() + tok.text.size(), x);
      if (err != std::errc{} || e != tok.text.data() + tok.text.size() || (!allow_negative && x < 0) ||
          x > std::numeric_limits<std::int32_t>::max() || x < std::numeric_limits<std::int32_t>::min()) {
        fail(tok, std::string("an integer number of bytes for the ") + what);
      }
      return x;
    };
    if (next_is_signed_number()) c.packet_overhead = static_cast<std::int32_t>(integer(tokens_[i_++], true, "packet overhead"));
    if (next_is_number()) c.cell_size = static_cast<std::uint32_t>(integer(tokens_[i_++], false, "cell size"));
    if (next_is_signed_number()) c.cell_overhead = static_cast<std::int32_t>(integer(tokens_[i_++], true, "cell overhead"));
  }

  std::string_view text_;
  std::vector<Token> tokens_;
  std::filesystem::path base_dir_;
  std::size_t i_ = 0;
};

}  // namespace

NetemConfig NetemConfig::parse(std::string_view text, const std::filesystem::path& base_dir) {
  return Parser(text, base_dir).run();
}

void NetemConfig::validate() const {
  auto check_fraction = [](double v, const char* what) {
    if (!(v >= 0.0 && v <= 1.0)) {
      throw InvalidArgument(std::string("netem: ") + what + " must be a probability in [0, 1] (0..100%), got " +
                                  std::to_string(v));
    }
  };
  if (delay.count() < 0 || jitter.count() < 0) throw InvalidArgument("netem: delay and jitter must be >= 0");
  check_fraction(delay_correlation, "delay correlation");
  check_fraction(loss.probability, "loss probability");
  check_fraction(loss.correlation, "loss correlation");
  for (double v : {loss.p13, loss.p31, loss.p32, loss.p23, loss.p14}) check_fraction(v, "loss state probability");
  for (double v : {loss.p, loss.r, loss.one_minus_h, loss.one_minus_k}) check_fraction(v, "gemodel probability");
  check_fraction(duplicate, "duplicate");
  check_fraction(duplicate_correlation, "duplicate correlation");
  check_fraction(corrupt, "corrupt");
  check_fraction(corrupt_correlation, "corrupt correlation");
  check_fraction(reorder, "reorder");
  check_fraction(reorder_correlation, "reorder correlation");
  if (loss.model == LossModel::state) {
    if (loss.p13 + loss.p14 > 1.0 + 1e-12) {
      throw InvalidArgument("netem: loss state needs p13 + p14 <= 100% (both leave state 1)");
    }
    if (loss.p31 + loss.p32 > 1.0 + 1e-12) {
      throw InvalidArgument("netem: loss state needs p31 + p32 <= 100% (both leave state 3)");
    }
  }
  if (distribution != Distribution::uniform && jitter.count() == 0) {
    throw InvalidArgument("netem: a delay distribution needs a jitter ('delay TIME JITTER distribution ...')");
  }
  if (reorder > 0.0 && delay.count() == 0 && !trace) {
    throw InvalidArgument("netem: reordering is not possible without some delay ('delay TIME reorder ...'), as in tc");
  }
  if (gap > 0 && reorder == 0.0) {
    throw InvalidArgument("netem: gap needs a reorder probability ('reorder PERCENT gap N'), as in tc");
  }
  if ((distribution == Distribution::file) != distribution_file.has_value()) {
    throw InvalidArgument("netem: distribution 'file' goes with distribution_file (and only with it)");
  }
  if (distribution_file && (distribution_file->table.empty() || distribution_file->table.size() > 16384)) {
    throw InvalidArgument("netem: a distribution table needs 1..16384 entries");
  }
  if (trace && trace->entries.empty()) {
    throw InvalidArgument("netem: trace '" + trace->path + "' has no entries (load them with load_trace_csv)");
  }
  if (trace && (trace->path.empty() || std::any_of(trace->path.begin(), trace->path.end(), [](char ch) {
                  return std::isspace(static_cast<unsigned char>(ch)) != 0;
                }))) {
    throw InvalidArgument("netem: a trace path must be non-empty and without blanks (the profile is blank-separated)");
  }
  if (trace && (delay.count() != 0 || jitter.count() != 0)) {
    throw InvalidArgument("netem: 'trace' replaces 'delay'; give one or the other");
  }
  if (blackout && (blackout->from < core::Nanos{0} || blackout->duration <= core::Nanos{0})) {
    throw InvalidArgument("netem: a blackout needs a start >= 0 and a length > 0 ('blackout 3s 5s')");
  }
  if (rate_bytes_per_s == 0 && (packet_overhead != 0 || cell_size != 0 || cell_overhead != 0)) {
    throw InvalidArgument("netem: packet/cell overheads need a rate");
  }
}

std::string NetemConfig::to_string() const {
  std::string s;
  auto add = [&s](const std::string& part) {
    if (!s.empty()) s += ' ';
    s += part;
  };
  if (limit != 0) add("limit " + std::to_string(limit));
  if (delay.count() != 0 || jitter.count() != 0 || delay_correlation != 0.0) {
    std::string d = "delay " + format_time(delay);
    if (jitter.count() != 0 || delay_correlation != 0.0) d += " " + format_time(jitter);
    if (delay_correlation != 0.0) d += " " + format_percent(delay_correlation);
    add(d);
  }
  if (distribution == Distribution::file && distribution_file) {
    add("distribution " + distribution_file->path);
  } else if (distribution != Distribution::uniform) {
    add(std::string("distribution ") + distribution_name(distribution));
  }
  switch (loss.model) {
    case LossModel::none: break;
    case LossModel::random: {
      std::string l = "loss random " + format_percent(loss.probability);
      if (loss.correlation != 0.0) l += " " + format_percent(loss.correlation);
      add(l);
      break;
    }
    case LossModel::state:
      add("loss state " + format_percent(loss.p13) + " " + format_percent(loss.p31) + " " + format_percent(loss.p32) +
          " " + format_percent(loss.p23) + " " + format_percent(loss.p14));
      break;
    case LossModel::gemodel:
      add("loss gemodel " + format_percent(loss.p) + " " + format_percent(loss.r) + " " +
          format_percent(loss.one_minus_h) + " " + format_percent(loss.one_minus_k));
      break;
  }
  auto prob = [&add](const char* name, double p, double corr) {
    if (p == 0.0 && corr == 0.0) return;
    std::string x = std::string(name) + " " + format_percent(p);
    if (corr != 0.0) x += " " + format_percent(corr);
    add(x);
  };
  prob("duplicate", duplicate, duplicate_correlation);
  prob("corrupt", corrupt, corrupt_correlation);
  prob("reorder", reorder, reorder_correlation);
  if (gap != 0 && !(gap == 1 && reorder > 0.0)) add("gap " + std::to_string(gap));
  if (rate_bytes_per_s != 0) {
    std::string r = "rate " + format_rate(rate_bytes_per_s);
    if (packet_overhead != 0 || cell_size != 0 || cell_overhead != 0) r += " " + std::to_string(packet_overhead);
    if (cell_size != 0 || cell_overhead != 0) r += " " + std::to_string(cell_size);
    if (cell_overhead != 0) r += " " + std::to_string(cell_overhead);
    add(r);
  }
  if (no_reorder) add("noreorder");
  if (trace) add("trace " + trace->path + (trace->repeat ? "" : " once"));
  if (blackout) add("blackout " + format_time(blackout->from) + " " + format_time(blackout->duration));
  return s;
}

namespace {
// Opens a profile's data file: only regular files of bounded size (a profile naming /dev/zero
// or a huge file must fail, not hang or exhaust memory at setup).
std::istringstream open_data_file(const std::filesystem::path& file, const char* what, std::size_t max_bytes) {
  std::string why;
  std::optional<std::string> text = core::read_regular_file(file, {.max_bytes = max_bytes}, why);
  if (!text) throw InvalidArgument(std::string(what) + " '" + file.string() + "': " + why);
  return std::istringstream(std::move(*text));
}
}  // namespace

std::vector<std::int16_t> load_distribution_file(const std::filesystem::path& file) {
  // iproute2 get_distribution(): '#' lines skipped, integers (strtol base 0) separated by blanks.
  std::istringstream in = open_data_file(file, "distribution file", std::size_t{1} << 20);
  std::vector<std::int16_t> table;
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::size_t field = 0;
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
      ++field;
      const std::string word = line.substr(i, j - i);
      std::size_t used = 0;
      long v = 0;
      try {
        v = std::stol(word, &used, 0);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != word.size() || v < std::numeric_limits<std::int16_t>::min() ||
          v > std::numeric_limits<std::int16_t>::max()) {
        throw InvalidArgument("distribution file '" + file.string() + "' line " + std::to_string(line_no) +
                                    " field " + std::to_string(field) +
                                    ": expected an integer -32768..32767 (a quantile x 8192), got '" + word + "'");
      }
      if (table.size() >= 16384) {
        throw InvalidArgument("distribution file '" + file.string() + "' line " + std::to_string(line_no) +
                                    ": more than 16384 values (netem's limit)");
      }
      table.push_back(static_cast<std::int16_t>(v));
      i = j;
    }
  }
  if (table.empty()) throw InvalidArgument("distribution file '" + file.string() + "': no values");
  return table;
}

std::vector<TraceEntry> load_trace_csv(const std::filesystem::path& file) {
  std::istringstream in = open_data_file(file, "trace file", std::size_t{1} << 30);
  std::vector<TraceEntry> entries;
  std::string line;
  std::size_t line_no = 0;
  bool first_data_line = true;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::string_view v(line);
    while (!v.empty() && std::isspace(static_cast<unsigned char>(v.front()))) v.remove_prefix(1);
    while (!v.empty() && std::isspace(static_cast<unsigned char>(v.back()))) v.remove_suffix(1);
    if (v.empty() || v.front() == '#') continue;
    const std::size_t comma = v.find(',');
    auto trim = [](std::string_view x) {
      while (!x.empty() && std::isspace(static_cast<unsigned char>(x.front()))) x.remove_prefix(1);
      while (!x.empty() && std::isspace(static_cast<unsigned char>(x.back()))) x.remove_suffix(1);
      return x;
    };
    const std::string_view delay_field = trim(v.substr(0, comma));
    const std::string_view lost_field = comma == std::string_view::npos ? std::string_view{} : trim(v.substr(comma + 1));
    const bool was_first = first_data_line;
    first_data_line = false;
    if (was_first && !delay_field.empty() && !std::isdigit(static_cast<unsigned char>(delay_field[0])) &&
        delay_field[0] != '.') {
      continue;  // a header line such as "delay_ms,lost"
    }
    auto where = [&](int field) {
      return "trace file '" + file.string() + "' line " + std::to_string(line_no) + " field " + std::to_string(field);
    };
    std::uint64_t ns = 0;
    if (!parse_scaled_decimal(delay_field, 1'000'000, ns)) {
      throw InvalidArgument(where(1) + ": expected a delay in milliseconds >= 0 (e.g. 12.5), got '" +
                                  std::string(delay_field) + "'");
    }
    TraceEntry e;
    e.delay = core::Nanos{static_cast<std::int64_t>(ns)};
    if (comma != std::string_view::npos) {
      if (lost_field == "1") e.lost = true;
      else if (lost_field == "0" || lost_field.empty()) e.lost = false;
      else throw InvalidArgument(where(2) + ": expected a loss marker 0 or 1, got '" + std::string(lost_field) + "'");
      if (lost_field.find(',') != std::string_view::npos) {
        throw InvalidArgument(where(3) + ": expected at most two fields (DELAY_MS,LOST)");
      }
    }
    entries.push_back(e);
  }
  if (entries.empty()) throw InvalidArgument("trace file '" + file.string() + "': no delay lines");
  return entries;
}

std::uint32_t to_netem_probability(double fraction) noexcept {
  if (!(fraction > 0.0)) return 0;
  if (fraction >= 1.0) return std::numeric_limits<std::uint32_t>::max();
  return static_cast<std::uint32_t>(std::rint(fraction * static_cast<double>(std::numeric_limits<std::uint32_t>::max())));
}

core::Nanos packet_time(const NetemConfig& config, std::size_t bytes) noexcept {
  if (config.rate_bytes_per_s == 0) return core::Nanos{0};
  std::int64_t len = static_cast<std::int64_t>(bytes + kWireOverheadBytes) + config.packet_overhead;
  if (len < 0) len = 0;
  if (config.cell_size != 0) {
    std::int64_t cells = len / config.cell_size;
    if (len > cells * static_cast<std::int64_t>(config.cell_size)) ++cells;  // a partial cell costs a whole one
    len = cells * (static_cast<std::int64_t>(config.cell_size) + config.cell_overhead);
    if (len < 0) len = 0;
  }
  const u128 ns = static_cast<u128>(len) * 1'000'000'000ULL / config.rate_bytes_per_s;
  return core::Nanos{static_cast<std::int64_t>(ns)};
}

}  // namespace telementor::netem
