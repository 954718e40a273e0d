# ve_station/: the VE station (Appendix C.2).
#   telementor::ve_link  HRTC <-> VE station TCP channel (Boost.Asio, Protobuf; no DDS).
#                        The hrtc links this for VeLinkServer.
#   telementor::ve       the DDS scene bus between VE stations, recorder and session view.
#                        Fast DDS is a PRIVATE dependency, its headers only in src/dds/.
#   ve_station           the executable (app/).
find_package(Boost 1.74 REQUIRED)

file(GLOB TELEMENTOR_VE_LINK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/link/*.cpp)
add_library(telementor_ve_link ${TELEMENTOR_VE_LINK_SOURCES})
add_library(telementor::ve_link ALIAS telementor_ve_link)
target_include_directories(telementor_ve_link PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_ve_link
  PUBLIC telementor::proto Threads::Threads
  PRIVATE Boost::headers)
telementor_add_warnings(telementor_ve_link)

find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
file(GLOB TELEMENTOR_VE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/src/dds/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/scene/*.cpp)
if(NOT TELEMENTOR_VE_SOURCES)
  return()
endif()
add_library(telementor_ve ${TELEMENTOR_VE_SOURCES})
add_library(telementor::ve ALIAS telementor_ve)
target_include_directories(telementor_ve PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_ve
  PUBLIC telementor::ve_link telementor::proto
  PRIVATE fastrtps fastcdr)
# Where the default transport profile lives, so the station finds it from the build tree.
target_compile_definitions(telementor_ve PRIVATE
  TELEMENTOR_DEFAULT_DDS_PROFILE="${PROJECT_SOURCE_DIR}/configs/dds_profile.xml")
telementor_add_warnings(telementor_ve)

find_package(CLI11 2 REQUIRED)
file(GLOB TELEMENTOR_VE_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/*.cpp)
if(TELEMENTOR_VE_APP_SOURCES)
  find_package(nlohmann_json 3 REQUIRED)
  add_executable(ve_station ${TELEMENTOR_VE_APP_SOURCES})
  target_link_libraries(ve_station PRIVATE telementor::ve CLI11::CLI11 nlohmann_json::nlohmann_json)
  telementor_add_warnings(ve_station)
endif()
