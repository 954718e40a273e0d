# Integration tests: real processes on 127.0.0.1 (hrtc, ve_station and the telementor CLI).
# Each *_test.cpp is one executable; all of them may spawn any of the programs, so each
# depends on every program that exists.
find_package(nlohmann_json 3 REQUIRED)
# ve_channel_test talks to the hrtc as a VE station does (telementor::ve_link).
set(_ve_libs)
if(TARGET telementor_ve_link)
  set(_ve_libs telementor::ve_link)
endif()
# The fault and two-host tests time link outages in ms against 1 kHz servos: one at a time.
telementor_add_tests_in_folder(LIBS telementor::hrtc nlohmann_json::nlohmann_json ${_ve_libs} LABELS integration
                               SERIAL faults_test netns_test)
file(GLOB TELEMENTOR_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TELEMENTOR_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  foreach(program hrtc telementor ve_station)
    if(TARGET ${program})
      add_dependencies(integration_${name} ${program})
    endif()
  endforeach()
endforeach()
