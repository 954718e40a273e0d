# ve_station/: the VE station (Appendix C.2; telementor::ve_station): the Fast DDS scene bus
# between stations, the recorder and the session view, and the ve_station executable (app/).
# Fast DDS is PRIVATE: its headers stay in src/dds/.
add_library(telementor_ve_station
  src/dds/dds_scene_bus.cpp
  src/dds/opaque_bytes_type.cpp
  src/dds/opaque_cdr.cpp
  src/pose_recorder.cpp
  src/scene_view.cpp
  src/ve_station.cpp
  src/web/web_frame.cpp
  src/web/web_server.cpp
  src/web/web_station.cpp)
add_library(telementor::ve_station ALIAS telementor_ve_station)
target_include_directories(telementor_ve_station PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_ve_station
  PUBLIC telementor::ve_link telementor::proto nlohmann_json::nlohmann_json
  PRIVATE fastrtps fastcdr Boost::headers Threads::Threads)
# Where the default transport profile lives, so the station finds it from the build tree.
target_compile_definitions(telementor_ve_station PRIVATE
  TELEMENTOR_DEFAULT_DDS_PROFILE="${PROJECT_SOURCE_DIR}/configs/dds_profile.xml"
  TELEMENTOR_WEB_ROOT="${CMAKE_CURRENT_BINARY_DIR}/web")
telementor_add_warnings(telementor_ve_station)

add_executable(ve_station app/main.cpp)
target_link_libraries(ve_station PRIVATE telementor::ve_station CLI11::CLI11 nlohmann_json::nlohmann_json)
telementor_add_warnings(ve_station)

# The web page (ve_station --web): our files and three.js's one module file, copied into the
# build tree where the station serves them from. three.js comes from npm, pinned in
# web/package-lock.json; tools/install-deps.sh runs `npm ci` in web/ (no CDN, no bundler).
set(web_src ${CMAKE_CURRENT_SOURCE_DIR}/web)
set(three_module ${web_src}/node_modules/three/build/three.module.js)
if(NOT EXISTS ${three_module})
  message(FATAL_ERROR "ve_station: ${three_module} is missing: run tools/install-deps.sh "
                      "(it runs `npm ci` in ve_station/web, from its package-lock.json)")
endif()
set(web_files index.html app.js style.css)
set(web_outputs)
foreach(f ${web_files})
  list(APPEND web_outputs ${CMAKE_CURRENT_BINARY_DIR}/web/${f})
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${web_src}/${f} ${CMAKE_CURRENT_BINARY_DIR}/web/${f}
    DEPENDS ${web_src}/${f} VERBATIM)
endforeach()
list(APPEND web_outputs ${CMAKE_CURRENT_BINARY_DIR}/web/three.module.js)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web/three.module.js
  COMMAND ${CMAKE_COMMAND} -E copy ${three_module} ${CMAKE_CURRENT_BINARY_DIR}/web/three.module.js
  DEPENDS ${three_module} ${web_src}/package-lock.json VERBATIM)
add_custom_target(ve_station_web DEPENDS ${web_outputs})
add_dependencies(ve_station ve_station_web)

# ve_web_load: N WebSocket clients on a station's page, figures printed (a benchmark, not a
# test); docs/ve_station.md has a run.
add_executable(ve_web_load bench/web_load.cpp)
target_link_libraries(ve_web_load PRIVATE telementor::core Boost::headers CLI11::CLI11 nlohmann_json::nlohmann_json
                      Threads::Threads)
telementor_add_warnings(ve_web_load)
