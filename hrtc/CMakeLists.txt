# hrtc/: the Haptic Real-Time Controller.
#   telementor::hrtc_base  the seams: clock, datagram transport, in-memory transport
#   telementor::security   datagram authentication, replay window, key files (src/security/)
#   telementor::link       wire codec, UDP channel, clock sync, jitter buffer (src/link/)
#   telementor::hrtc       servo thread, devices, hands, controller, config (src/servo/)
#   hrtc                   the executable (app/)
# Sources are picked up per folder so components grow without editing this file.

add_library(telementor_hrtc_base
  src/base/transport.cpp
  src/base/memory_transport.cpp)
add_library(telementor::hrtc_base ALIAS telementor_hrtc_base)
target_include_directories(telementor_hrtc_base PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_hrtc_base PUBLIC Threads::Threads)
telementor_add_warnings(telementor_hrtc_base)

file(GLOB TELEMENTOR_SECURITY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/security/*.cpp)
if(TELEMENTOR_SECURITY_SOURCES)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
  add_library(telementor_security ${TELEMENTOR_SECURITY_SOURCES})
  add_library(telementor::security ALIAS telementor_security)
  target_link_libraries(telementor_security PUBLIC telementor::hrtc_base PRIVATE PkgConfig::SODIUM)
  telementor_add_warnings(telementor_security)
endif()

file(GLOB TELEMENTOR_LINK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/link/*.cpp)
if(TELEMENTOR_LINK_SOURCES)
  find_package(Boost 1.74 REQUIRED)
  add_library(telementor_link ${TELEMENTOR_LINK_SOURCES})
  add_library(telementor::link ALIAS telementor_link)
  target_link_libraries(telementor_link
    PUBLIC telementor::hrtc_base telementor::proto telementor::predictor telementor::netem
    PRIVATE Boost::headers)
  telementor_add_warnings(telementor_link)
endif()

file(GLOB TELEMENTOR_SERVO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/servo/*.cpp)
if(TELEMENTOR_SERVO_SOURCES)
  find_package(yaml-cpp REQUIRED)
  find_package(Boost 1.74 REQUIRED)
  add_library(telementor_hrtc ${TELEMENTOR_SERVO_SOURCES})
  add_library(telementor::hrtc ALIAS telementor_hrtc)
  target_link_libraries(telementor_hrtc
    PUBLIC telementor::hrtc_base telementor::predictor Eigen3::Eigen
    PRIVATE yaml-cpp Boost::headers)
  if(TARGET telementor_link)
    target_link_libraries(telementor_hrtc PUBLIC telementor::link)
  endif()
  telementor_add_warnings(telementor_hrtc)
endif()

file(GLOB TELEMENTOR_HRTC_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/*.cpp)
if(TELEMENTOR_HRTC_APP_SOURCES)
  find_package(CLI11 2 REQUIRED)
  add_executable(hrtc ${TELEMENTOR_HRTC_APP_SOURCES})
  target_link_libraries(hrtc PRIVATE telementor::hrtc CLI11::CLI11)
  if(TARGET telementor_security)
    target_link_libraries(hrtc PRIVATE telementor::security)  # the authenticated haptic link
  endif()
  # The VE station channel (DDS-free); ve_station/ is added after hrtc/, hence the test on
  # the option. Without it app/ve_bridge.cpp compiles to "not available".
  if(TELEMENTOR_BUILD_VE AND EXISTS ${PROJECT_SOURCE_DIR}/ve_station/CMakeLists.txt)
    target_link_libraries(hrtc PRIVATE telementor::ve_link)
  endif()
  telementor_add_warnings(hrtc)
endif()
