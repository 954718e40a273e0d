// Fuzzes the site configuration loader (hrtc::parse_config: YAML via yaml-cpp, then the
// typed, validated structs). Any text parses or throws ConfigError (documented: file, line,
// column, key); any other exception or a crash is a finding. Inputs mentioning `profile` or
// `trace` are skipped: those keys make the loader read other files (the netem text itself is
// fuzzed by netem_config). Relative paths resolve against a folder that does not exist.
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "telementor/hrtc/config.hpp"

using namespace telementor::hrtc;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (text.find("profile") != std::string_view::npos || text.find("trace") != std::string_view::npos) return 0;
  try {
    (void)parse_config(text, "fuzz.yaml", "/nonexistent-telementor-fuzz");
  } catch (const telementor::ConfigError& e) {
    FUZZ_CHECK(std::string_view(e.what()).find("fuzz.yaml") != std::string_view::npos);
  }
  return 0;
}
