// telementor keygen -o FILE [--force] [--base64]: a fresh 32-byte session key for the haptic
// link, written with mode 0600. Copy the same file to both sites over a trusted channel.
#include <iostream>

#include "command.hpp"
#include "telementor/security/key_file.hpp"

namespace {

using namespace telementor::security;

const bool registered = telementor::cli::register_command(
    {"keygen", "Make a session key file (32 random bytes, mode 0600) for the authenticated haptic link",
     [](CLI::App& sub) -> telementor::cli::Runner {
       auto path = std::make_shared<std::string>();
       auto force = std::make_shared<bool>(false);
       auto base64 = std::make_shared<bool>(false);
       sub.add_option("-o,--output", *path, "Key file to create (refused if it exists, unless --force)")->required();
       sub.add_flag("--force", *force, "Replace an existing key file");
       sub.add_flag("--base64", *base64, "Write the key as base64 instead of hex");
       sub.footer("Example:\n  telementor keygen -o site.key   # then copy site.key to the other site (scp, mode 0600)");
       return [=]() {
         if (path->empty()) throw telementor::UsageError("--output must name a file");
         const SessionKey key = SessionKey::generate();
         try {
           write_key_file(*path, key, *force, *base64 ? KeyEncoding::base64 : KeyEncoding::hex);
         } catch (const telementor::KeyFileError& e) {
           throw telementor::UsageError(e.what());
         }
         std::cout << "wrote " << *path << " (mode 0600), fingerprint " << key_fingerprint(key)
                   << "\ncopy it to the other site over a trusted channel and compare fingerprints with "
                      "'telementor keycheck "
                   << *path << "'\n";
         return 0;
       };
     }});

}  // namespace
