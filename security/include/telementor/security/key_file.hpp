#pragma once
// Session key files: 32 bytes as text, one key line plus comments, readable by the owner only.
//
//   # telementor session key (32 bytes, hex). Keep private: mode 0600.
//   9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08
//
// The key line is 64 hex digits (either case) or 44 characters of standard base64 ending in
// one '='. Lines starting with '#' and blank lines are ignored; leading/trailing spaces, tabs
// and '\r' are trimmed. Exactly one key line is allowed.

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

#include "telementor/error.hpp"
#include "telementor/security/authenticator.hpp"

namespace telementor::security {

/// Parses key-file text; `name` (the file name) prefixes every error ("name:line: ...").
/// Throws KeyFileError on anything but exactly one well-formed 32-byte key line.
[[nodiscard]] SessionKey parse_key_text(std::string_view text, std::string_view name);

/// Loads a key file. Refuses, with KeyFileError naming `path`: a missing or unreadable file,
/// a non-regular file, a file that group or others may access (mode & 077: fix with
/// chmod 600), a file over 4 KiB, and any parse error. Setup only.
[[nodiscard]] SessionKey load_key_file(const std::filesystem::path& path);

enum class KeyEncoding { hex, base64 };

/// The text of a key file for `key` (comment line + key line + '\n').
[[nodiscard]] std::string format_key_text(const SessionKey& key, KeyEncoding encoding = KeyEncoding::hex);

/// Writes `key` to `path` with mode 0600, atomically (temporary file in the same folder,
/// then rename). Refuses to replace an existing file unless `overwrite`. Throws KeyFileError.
void write_key_file(const std::filesystem::path& path, const SessionKey& key, bool overwrite,
                    KeyEncoding encoding = KeyEncoding::hex);

/// A short public fingerprint of a key (first 8 bytes of BLAKE2b-256 over it, hex), so two
/// sites can compare keys over the phone without revealing them.
[[nodiscard]] std::string key_fingerprint(const SessionKey& key);

}  // namespace telementor::security
