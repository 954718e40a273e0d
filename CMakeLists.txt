cmake_minimum_required(VERSION 3.25)
project(telementor VERSION 0.1.0 LANGUAGES CXX)

# C++20 everywhere, set per target through telementor_add_warnings' companion below.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TELEMENTOR_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(TELEMENTOR_BUILD_TESTS "Build the unit and integration tests" ON)
option(TELEMENTOR_BUILD_BENCH "Build the Google Benchmarks under tools/bench" ON)
option(TELEMENTOR_BUILD_VE "Build the VE station (Fast DDS)" ON)
set(TELEMENTOR_SANITIZE "" CACHE STRING "Sanitizer build: '', 'address' (ASan+UBSan) or 'thread' (TSan)")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TelementorWarnings)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# Components: each directory owns its targets; a component is added once its CMakeLists exists.
foreach(component predictor netem proto hrtc ve_station tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
    if(component STREQUAL "ve_station" AND NOT TELEMENTOR_BUILD_VE)
      continue()
    endif()
    add_subdirectory(${component})
  endif()
endforeach()

if(TELEMENTOR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
