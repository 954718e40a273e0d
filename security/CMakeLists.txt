# security/: authenticated datagrams (a DatagramTransport decorator), the replay window and
# session key files (telementor::security). libsodium stays private.
add_library(telementor_security
  src/authenticator.cpp
  src/challenge.cpp
  src/key_file.cpp)
add_library(telementor::security ALIAS telementor_security)
target_include_directories(telementor_security PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_security PUBLIC telementor::core PRIVATE PkgConfig::SODIUM)
telementor_add_warnings(telementor_security)
