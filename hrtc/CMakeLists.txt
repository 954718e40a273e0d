# hrtc/: the Haptic Real-Time Controller (telementor::hrtc): the servo thread, devices, hands,
# the guiding-force controller, the site config and the simulated pair; and the hrtc
# executable (app/), which adds the UDP site link and the VE station channel.
add_library(telementor_hrtc
  src/config.cpp
  src/configs_dir.cpp
  src/controller.cpp
  src/device.cpp
  src/hand.cpp
  src/host_baseline.cpp
  src/passivity.cpp
  src/report.cpp
  src/servo.cpp
  src/simulated_pair.cpp
  src/site.cpp
  src/yaml_map.cpp)
add_library(telementor::hrtc ALIAS telementor_hrtc)
target_include_directories(telementor_hrtc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_hrtc
  PUBLIC telementor::core telementor::predictor telementor::link Eigen3::Eigen nlohmann_json::nlohmann_json
         yaml-cpp  # yaml_map.hpp, the reusable config reader, is public
  PRIVATE telementor::netem Boost::headers)
telementor_add_warnings(telementor_hrtc)
# The build tree's configs, found when the binary runs from it (configs_dir.hpp).
target_compile_definitions(telementor_hrtc PRIVATE TELEMENTOR_SOURCE_CONFIGS_DIR="${PROJECT_SOURCE_DIR}/configs")

add_executable(hrtc
  app/main.cpp
  app/site_link.cpp
  app/ve_bridge.cpp)
target_link_libraries(hrtc PRIVATE
  telementor::hrtc telementor::security telementor::netem telementor::ve_link CLI11::CLI11 nlohmann_json::nlohmann_json)
telementor_add_warnings(hrtc)
