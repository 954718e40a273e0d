# ve_link/: the local TCP channel between an HRTC and its VE station (telementor::ve_link):
# frame codec, the HRTC's server, the station's client, and the plain types they exchange.
# Boost.Asio and Protobuf; no DDS, so the hrtc builds it without Fast DDS. The predictor
# library only for its method names (predictor/method.hpp), the one spelling.
add_library(telementor_ve_link
  src/frame_codec.cpp
  src/proto_convert.cpp
  src/ve_link_client.cpp
  src/ve_link_server.cpp)
add_library(telementor::ve_link ALIAS telementor_ve_link)
target_include_directories(telementor_ve_link PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_ve_link
  PUBLIC telementor::core telementor::predictor telementor::proto telementor::security
  PRIVATE Boost::headers)
telementor_add_warnings(telementor_ve_link)
