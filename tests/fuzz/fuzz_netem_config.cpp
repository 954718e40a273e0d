// Fuzzes the tc-netem profile parser (netem::NetemConfig::parse), which reads profiles from
// configs and the command line. Any text parses or throws telementor::InvalidArgument; a parsed
// profile prints back to text that parses to an equal profile (the documented round trip).
// Inputs naming a trace file are skipped: they would make the fuzzer read arbitrary files.
#include <stdexcept>
#include <string_view>

#include "fuzz_check.hpp"
#include "telementor/error.hpp"
#include "telementor/netem/config.hpp"

using telementor::netem::NetemConfig;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (text.find("trace") != std::string_view::npos) return 0;
  NetemConfig c;
  try {
    c = NetemConfig::parse(text, "/nonexistent-telementor-fuzz");
  } catch (const telementor::InvalidArgument&) {
    return 0;
  }
  const NetemConfig again = NetemConfig::parse(c.to_string(), "/nonexistent-telementor-fuzz");
  FUZZ_CHECK(again == c);
  return 0;
}
