// telementor keycheck FILE: loads a session key file as the link would (permissions, format)
// and prints its public fingerprint, so two sites can confirm they hold the same key.
#include <iostream>

#include "command.hpp"
#include "telementor/security/key_file.hpp"

namespace {

using namespace telementor::security;

const bool registered = telementor::cli::register_command(
    {"keycheck", "Check a session key file (mode, format) and print its fingerprint",
     [](CLI::App& sub) -> telementor::cli::Runner {
       auto path = std::make_shared<std::string>();
       sub.add_option("file", *path, "Key file to check")->required();
       sub.footer("Example:\n  telementor keycheck site.key   # compare the fingerprint with the other site");
       return [=]() {
         try {
           const SessionKey key = load_key_file(*path);
           std::cout << *path << ": ok, fingerprint " << key_fingerprint(key) << "\n";
         } catch (const telementor::KeyFileError& e) {
           std::cerr << "telementor keycheck: " << e.what() << "\n";
           return 1;
         }
         return 0;
       };
     }});

}  // namespace
