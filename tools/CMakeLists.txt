# tools/: the telementor CLI (cli/, one file per subcommand), the sweep library (sweep/) and
# the Google Benchmarks (bench/). Nothing here uses Fast DDS: `pair` starts ve_station as a
# process.
add_subdirectory(sweep)

add_executable(telementor
  cli/channel.cpp
  cli/estimate.cpp
  cli/estimate_bench.cpp
  cli/estimate_family.cpp
  cli/hardness.cpp
  cli/identify.cpp
  cli/keycheck.cpp
  cli/keygen.cpp
  cli/main.cpp
  cli/pair.cpp
  cli/passivity_grid.cpp
  cli/render_session.cpp
  cli/stick_on_ball_config.cpp
  cli/report.cpp
  cli/rt_check.cpp
  cli/session.cpp
  cli/sweep.cpp
  cli/trajectory.cpp)
target_link_libraries(telementor PRIVATE
  telementor::core telementor::predictor telementor::netem telementor::security telementor::link
  telementor::hrtc telementor::rendering telementor::sweep CLI11::CLI11 nlohmann_json::nlohmann_json Boost::headers)
telementor_add_warnings(telementor)
# One file per subcommand, nearly all of them parse CLI11 and nlohmann::json: about 5 s of
# a sanitizer build's CPU per file, once with a precompiled header.
target_precompile_headers(telementor PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp>)

if(TELEMENTOR_BUILD_BENCH)
  # telementor_add_bench(<name> LIBS ...): bench/<name>.cpp, a Google Benchmark or a figures CLI.
  function(telementor_add_bench name)
    cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
    add_executable(${name} bench/${name}.cpp)
    target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark Threads::Threads)
    telementor_add_warnings(${name})
  endfunction()
  telementor_add_bench(link_bench LIBS telementor::link telementor::netem)
  telementor_add_bench(netem_bench LIBS telementor::netem)
  telementor_add_bench(predictor_bench LIBS telementor::predictor)
  telementor_add_bench(remote_predictor_bench LIBS telementor::predictor)
  telementor_add_bench(rendering_bench LIBS telementor::rendering)
  telementor_add_bench(security_bench LIBS telementor::security PkgConfig::SODIUM)
  # The flood campaign's sender (tools/flood_campaign.py): a figures CLI, not a benchmark.
  telementor_add_bench(flood LIBS telementor::security CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()
