# netem/: the in-process tc-netem emulator (a DatagramTransport decorator).
add_library(telementor_netem
  src/config.cpp
  src/distribution.cpp
  src/transport.cpp)
add_library(telementor::netem ALIAS telementor_netem)
target_include_directories(telementor_netem PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_netem PUBLIC telementor::core)
telementor_add_warnings(telementor_netem)
