# Integration tests: real processes on 127.0.0.1 (hrtc, ve_station and the telementor CLI).
# Each *_test.cpp is one executable; all of them may spawn any of the programs, so each
# depends on every program that exists.
find_package(nlohmann_json 3 REQUIRED)
# ve_channel_test talks to the hrtc as a VE station does (telementor::ve_link).
set(_ve_libs)
if(TARGET telementor_ve_link)
  set(_ve_libs telementor::ve_link)
endif()
# Every one of them runs real 1 kHz servos (SCHED_FIFO when permitted) and times links in
# ms: two sessions at once on a 2-core machine starve each other's threads (a pair test next
# to another pair test saw 12 mm instead of 4 mm of tracking error). One at a time.
file(GLOB _integration_sources RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
string(REPLACE ".cpp" "" _integration_names "${_integration_sources}")
telementor_add_tests_in_folder(LIBS telementor::hrtc nlohmann_json::nlohmann_json ${_ve_libs} LABELS integration
                               SERIAL ${_integration_names})
file(GLOB TELEMENTOR_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TELEMENTOR_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  foreach(program hrtc telementor ve_station)
    if(TARGET ${program})
      add_dependencies(integration_${name} ${program})
    endif()
  endforeach()
endforeach()
