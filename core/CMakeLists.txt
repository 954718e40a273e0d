# core/: what every layer shares and nothing of ours is below: the exception hierarchy
# (telementor::Error, in telementor/error.hpp), the clock and datagram-transport seams, the
# in-memory transport, the duration histogram, the triple buffer and doorbell, the real-time
# set-up, the address allow-list and child processes with free ports (telementor::core).
add_library(telementor_core
  src/allow_list.cpp
  src/doorbell.cpp
  src/duration.cpp
  src/error.cpp
  src/histogram.cpp
  src/memory_transport.cpp
  src/process.cpp
  src/regular_file.cpp
  src/thread_priority.cpp
  src/transport.cpp
  src/vocabulary.cpp)
add_library(telementor::core ALIAS telementor_core)
target_include_directories(telementor_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# CLI11 (header-only) for command_line.hpp, the one parse-and-exit-code step of our programs.
target_link_libraries(telementor_core PUBLIC Threads::Threads CLI11::CLI11)
telementor_add_warnings(telementor_core)
