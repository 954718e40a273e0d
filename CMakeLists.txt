cmake_minimum_required(VERSION 3.25)
project(telementor VERSION 0.1.0 LANGUAGES CXX)

# C++20 everywhere (telementor_add_warnings also sets it per target).
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TELEMENTOR_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(TELEMENTOR_BUILD_TESTS "Build the unit and integration tests" ON)
option(TELEMENTOR_BUILD_BENCH "Build the Google Benchmarks under tools/bench" ON)
set(TELEMENTOR_SANITIZE "" CACHE STRING "Sanitizer build: '', 'address' (ASan+UBSan) or 'thread' (TSan)")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TelementorWarnings)
include(TelementorDependencies)

# The components, one layer after another: each links only what is added before it.
#   core        clock, datagram transport seam, in-memory transport, wake-ups, thread priority,
#               allow-list, duration histogram                          (no telementor deps)
#   predictor   estimation and prediction (Chapter 3)                    core
#   proto       Protobuf schemas of the haptic link and the VE channel
#   netem       the network emulator, a DatagramTransport decorator     core
#   security    datagram authentication, key files                      core
#   link        the haptic link: codec, channel, jitter buffer, UDP,     core predictor proto netem
#               the link stack (socket, emulator, authentication)        security
#   ve_link     the HRTC <-> VE station TCP channel (no DDS)            core proto
#   rendering   6-DOF rendering, compensations, identification (Ch. 4)  core predictor
#   hrtc        servo thread, devices, controller, config; the hrtc     link ve_link security netem
#   ve_station  the VE station, Fast DDS scene sharing                   ve_link
#   tools       the telementor CLI, the sweep, benchmarks               everything but ve_station
add_subdirectory(core)
add_subdirectory(predictor)
add_subdirectory(proto)
add_subdirectory(netem)
add_subdirectory(security)
add_subdirectory(link)
add_subdirectory(ve_link)
add_subdirectory(rendering)
add_subdirectory(hrtc)
add_subdirectory(ve_station)
add_subdirectory(tools)

# cmake --install: the three programs in bin/, the configs (with netem/ and the DDS profile)
# and the plot scripts in share/telementor/, where hrtc, pair, ve_station and the plots look
# for them beside the binary (hrtc/configs_dir.hpp, sweep/plot.hpp).
include(GNUInstallDirs)
install(TARGETS hrtc telementor ve_station RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/telementor/configs)
install(PROGRAMS tools/plot_session.py tools/plot_sweep.py tools/plot_hardness.py tools/plot_live.py DESTINATION ${CMAKE_INSTALL_DATADIR}/telementor)

if(TELEMENTOR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
