// Fuzzes the key-file parser (text a local user or a bad copy-paste controls). Any input
// either parses or throws KeyFileError with a message naming the file; anything else is a
// crash. A parsed key must survive format_key_text -> parse_key_text in both encodings.
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "telementor/security/key_file.hpp"

using namespace telementor::security;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const SessionKey k = parse_key_text(text, "fuzz.key");
    FUZZ_CHECK(parse_key_text(format_key_text(k, KeyEncoding::hex), "again").equals(k));
    FUZZ_CHECK(parse_key_text(format_key_text(k, KeyEncoding::base64), "again").equals(k));
  } catch (const telementor::KeyFileError& e) {
    FUZZ_CHECK(std::string_view(e.what()).substr(0, 8) == "fuzz.key");
  }
  return 0;
}
