#include "telementor/error.hpp"
#include "telementor/security/key_file.hpp"
#include "telementor/core/regular_file.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace telementor::security {

namespace {

constexpr std::size_t kHexChars = 2 * kKeyBytes;             // 64
constexpr std::size_t kBase64Chars = 4 * ((kKeyBytes + 2) / 3);  // 44
constexpr std::size_t kMaxKeyFileBytes = 4096;

bool is_hex(char c) noexcept {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}
bool is_base64(char c) noexcept {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '+' || c == '/';
}
int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return c - 'A' + 10;
}

// Printable rendering of one byte for an error message.
std::string show(char c) {
  const auto u = static_cast<unsigned char>(c);
  if (u >= 0x20 && u < 0x7f) return std::string("'") + c + "'";
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02x", u);
  return buf;
}

std::string where(std::string_view name, std::size_t line) {
  return std::string(name) + ":" + std::to_string(line) + ": ";
}

std::string_view trim(std::string_view s) noexcept {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

SessionKey decode_key_line(std::string_view key, std::string_view name, std::size_t line, std::size_t column0) {
  const std::string at = where(name, line);
  std::array<std::uint8_t, kKeyBytes> bytes{};
  bool all_hex = true;
  for (char c : key) all_hex = all_hex && is_hex(c);
  if (all_hex && key.size() == kHexChars) {
    for (std::size_t i = 0; i < kKeyBytes; ++i) {
      bytes[i] = static_cast<std::uint8_t>(hex_value(key[2 * i]) * 16 + hex_value(key[2 * i + 1]));
    }
    SessionKey k(bytes);
    sodium_memzero(bytes.data(), bytes.size());
    return k;
  }
  if (key.size() == kHexChars) {
    // 64 characters can only be hex: name the first one that is not (a 'g' is valid base64,
    // so the general check below would only say the length is wrong).
    for (std::size_t i = 0; i < key.size(); ++i)
      if (!is_hex(key[i]))
        throw KeyFileError(at + "column " + std::to_string(column0 + i + 1) + ": unexpected character " + show(key[i]) +
                           " (not a hex digit; a " + std::to_string(kHexChars) + "-character key is hex: 0-9, a-f)");
  }
  for (std::size_t i = 0; i < key.size(); ++i) {
    const char c = key[i];
    const bool pad_ok = c == '=' && i + 1 == key.size();
    if (!is_base64(c) && !pad_ok) {
      throw KeyFileError(at + "column " + std::to_string(column0 + i + 1) + ": unexpected character " + show(c) +
                         " in the key (expected " + std::to_string(kHexChars) + " hex digits or " +
                         std::to_string(kBase64Chars) + " base64 characters)");
    }
  }
  if (all_hex || key.size() != kBase64Chars || key.back() != '=') {
    throw KeyFileError(at + "the key is " + std::to_string(key.size()) + " characters; expected " +
                       std::to_string(kHexChars) + " hex digits or " + std::to_string(kBase64Chars) +
                       " base64 characters ending in '=' (a 32-byte key)");
  }
  std::size_t n = 0;
  if (sodium_base642bin(bytes.data(), bytes.size(), key.data(), key.size(), nullptr, &n, nullptr,
                        sodium_base64_VARIANT_ORIGINAL) != 0 ||
      n != kKeyBytes) {
    // libsodium also refuses non-canonical text (stray bits before the padding).
    throw KeyFileError(at + "the key is not valid canonical base64 for 32 bytes");
  }
  SessionKey k(bytes);
  sodium_memzero(bytes.data(), bytes.size());
  return k;
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

std::string errno_text(int e) { return std::strerror(e); }

}  // namespace

SessionKey parse_key_text(std::string_view text, std::string_view name) {
  std::optional<SessionKey> found;
  std::size_t found_line = 0;
  std::size_t line = 0;
  while (!text.empty() || line == 0) {
    ++line;
    const std::size_t nl = text.find('\n');
    const std::string_view raw = text.substr(0, nl);
    text = nl == std::string_view::npos ? std::string_view{} : text.substr(nl + 1);
    const std::string_view body = trim(raw);
    if (body.empty() || body.front() == '#') {
      if (text.empty()) break;
      continue;
    }
    if (found) {
      throw KeyFileError(where(name, line) + "a second key line (the first is on line " + std::to_string(found_line) +
                         "); a key file holds exactly one key");
    }
    found = decode_key_line(body, name, line, static_cast<std::size_t>(body.data() - raw.data()));
    found_line = line;
    if (text.empty()) break;
  }
  if (!found) {
    throw KeyFileError(std::string(name) + ": no key line (expected one line of " + std::to_string(kHexChars) +
                       " hex digits or " + std::to_string(kBase64Chars) + " base64 characters; make one with "
                       "'telementor keygen -o FILE')");
  }
  return *found;
}

SessionKey load_key_file(const std::filesystem::path& path) {
  const std::string name = "key file '" + path.string() + "'";
  // Opened non-blocking and without following a last symlink, checked on the descriptor
  // (core::read_regular_file): a FIFO, a device or a link fails at once with one line.
  std::string why;
  std::optional<std::string> text = core::read_regular_file(
      path, {.max_bytes = kMaxKeyFileBytes, .follow_symlinks = false, .owner_only = true}, why);
  if (!text) {
    if (why.rfind("mode ", 0) == 0) why += "; refusing it (run: chmod 600 " + path.string() + ")";
    if (why.find("No such file") != std::string::npos) why += " (make one with 'telementor keygen -o " + path.string() + "')";
    throw KeyFileError(name + ": " + why);
  }
  try {
    SessionKey k = parse_key_text(*text, path.string());
    sodium_memzero(text->data(), text->size());
    return k;
  } catch (...) {
    sodium_memzero(text->data(), text->size());
    throw;
  }
}

std::string format_key_text(const SessionKey& key, KeyEncoding encoding) {
  std::string out = "# telementor session key (32 bytes, ";
  out += encoding == KeyEncoding::hex ? "hex" : "base64";
  out += "), fingerprint " + key_fingerprint(key) + ". Keep private: mode 0600.\n";
  if (encoding == KeyEncoding::hex) {
    char hex[kHexChars + 1];
    sodium_bin2hex(hex, sizeof hex, key.bytes().data(), kKeyBytes);
    out.append(hex, kHexChars);
    sodium_memzero(hex, sizeof hex);
  } else {
    char b64[kBase64Chars + 1];
    sodium_bin2base64(b64, sizeof b64, key.bytes().data(), kKeyBytes, sodium_base64_VARIANT_ORIGINAL);
    out.append(b64, kBase64Chars);
    sodium_memzero(b64, sizeof b64);
  }
  out += '\n';
  return out;
}

void write_key_file(const std::filesystem::path& path, const SessionKey& key, bool overwrite, KeyEncoding encoding) {
  const std::string name = "key file '" + path.string() + "'";
  std::error_code ec;
  if (!overwrite && std::filesystem::symlink_status(path, ec).type() != std::filesystem::file_type::not_found) {
    throw KeyFileError(name + ": already exists; refusing to overwrite it (use --force to replace the key)");
  }
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  // Appended, not `"." + name`: at -O3 (the release tree tools/demo.sh builds) GCC 12 warns
  // -Wrestrict, a false positive, on the const char* + std::string&& that inserts at the front.
  std::string hidden = ".";
  hidden += path.filename().string();
  hidden += ".tmp-XXXXXX";
  std::string tmpl = (dir / hidden).string();
  // mkstemp creates the file with mode 0600 whatever the umask: the key never sits on disk
  // with wider permissions, not even briefly.
  Fd f{::mkstemp(tmpl.data())};
  if (f.fd < 0) throw KeyFileError(name + ": cannot create a file in '" + dir.string() + "': " + errno_text(errno));
  const auto fail = [&](const std::string& what) {
    const int e = errno;
    ::unlink(tmpl.c_str());
    throw KeyFileError(name + ": " + what + ": " + errno_text(e));
  };
  if (::fchmod(f.fd, 0600) != 0) fail("chmod 0600 failed");
  std::string text = format_key_text(key, encoding);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t w = ::write(f.fd, text.data() + done, text.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      sodium_memzero(text.data(), text.size());
      fail("write failed");
    }
    done += static_cast<std::size_t>(w);
  }
  sodium_memzero(text.data(), text.size());
  if (::fsync(f.fd) != 0) fail("fsync failed");
  ::close(f.fd);
  f.fd = -1;
  if (overwrite) {
    if (::rename(tmpl.c_str(), path.c_str()) != 0) fail("rename into place failed");
  } else {
    // link() fails if the name appeared meanwhile: never clobber a key by a race.
    if (::link(tmpl.c_str(), path.c_str()) != 0) {
      if (errno == EEXIST) {
        ::unlink(tmpl.c_str());
        throw KeyFileError(name + ": already exists; refusing to overwrite it (use --force to replace the key)");
      }
      fail("cannot create it");
    }
    ::unlink(tmpl.c_str());
  }
}

std::string key_fingerprint(const SessionKey& key) {
  if (sodium_init() < 0) throw IoError("libsodium failed to initialise (sodium_init)");
  static constexpr unsigned char kDomain[] = "telementor key fingerprint v1";
  crypto_generichash_state st;
  unsigned char digest[32];
  crypto_generichash_init(&st, nullptr, 0, sizeof digest);
  crypto_generichash_update(&st, kDomain, sizeof kDomain - 1);
  crypto_generichash_update(&st, key.bytes().data(), kKeyBytes);
  crypto_generichash_final(&st, digest, sizeof digest);
  char hex[17];
  sodium_bin2hex(hex, sizeof hex, digest, 8);
  return std::string(hex, 16);
}

}  // namespace telementor::security
