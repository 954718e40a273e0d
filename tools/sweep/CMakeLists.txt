# tools/sweep/: the delay-sweep experiment (telementor sweep) as a library for the CLI and tests.
add_library(telementor_sweep experiment.cpp pipeline.cpp plot.cpp)
add_library(telementor::sweep ALIAS telementor_sweep)
target_include_directories(telementor_sweep PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_sweep
  PUBLIC telementor::predictor nlohmann_json::nlohmann_json
  PRIVATE telementor::hrtc telementor::link telementor::netem Boost::headers Threads::Threads)
target_compile_definitions(telementor_sweep PRIVATE
  TELEMENTOR_TOOLS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/..")
telementor_add_warnings(telementor_sweep)
