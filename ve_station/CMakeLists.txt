# ve_station/: the VE station (Appendix C.2; telementor::ve_station): the Fast DDS scene bus
# between stations, the recorder and the session view, and the ve_station executable (app/).
# Fast DDS is PRIVATE: its headers stay in src/dds/.
add_library(telementor_ve_station
  src/dds/dds_scene_bus.cpp
  src/dds/opaque_bytes_type.cpp
  src/dds/opaque_cdr.cpp
  src/pose_recorder.cpp
  src/scene_view.cpp
  src/ve_station.cpp)
add_library(telementor::ve_station ALIAS telementor_ve_station)
target_include_directories(telementor_ve_station PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_ve_station
  PUBLIC telementor::ve_link telementor::proto
  PRIVATE fastrtps fastcdr)
# Where the default transport profile lives, so the station finds it from the build tree.
target_compile_definitions(telementor_ve_station PRIVATE
  TELEMENTOR_DEFAULT_DDS_PROFILE="${PROJECT_SOURCE_DIR}/configs/dds_profile.xml")
telementor_add_warnings(telementor_ve_station)

add_executable(ve_station app/main.cpp)
target_link_libraries(ve_station PRIVATE telementor::ve_station CLI11::CLI11 nlohmann_json::nlohmann_json)
telementor_add_warnings(ve_station)
