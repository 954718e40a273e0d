# Integration tests: real processes on 127.0.0.1 (each *_test.cpp runs the telementor CLI).
find_package(nlohmann_json 3 REQUIRED)
file(GLOB TELEMENTOR_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TELEMENTOR_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  telementor_add_test(integration_${name} SOURCES ${src} LIBS nlohmann_json::nlohmann_json LABELS integration)
  add_dependencies(integration_${name} telementor)
endforeach()
