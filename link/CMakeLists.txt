# link/: the haptic link between the two sites (telementor::link): the servo-facing seam
# (RemoteLink), the wire codec, the UDP channel and its Asio socket, clock sync, the jitter
# buffer (Appendix C.4), the receive-side predictors, and the one link stack (socket ->
# emulator -> authentication -> channel) everything that runs the link builds.
# netem and security are PUBLIC: the stack's options and counters are their types.
add_library(telementor_link
  src/asio_udp_transport.cpp
  src/band_limited_predictor.cpp
  src/clock_sync.cpp
  src/haptic_channel.cpp
  src/haptic_link.cpp
  src/inline_link.cpp
  src/jitter_buffer.cpp
  src/link_codec.cpp
  src/link_stats.cpp
  src/stack.cpp
  src/state_predictor.cpp)
add_library(telementor::link ALIAS telementor_link)
target_include_directories(telementor_link PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_link
  PUBLIC telementor::core telementor::predictor telementor::proto telementor::netem telementor::security
  PRIVATE Boost::headers)
telementor_add_warnings(telementor_link)
