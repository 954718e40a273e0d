telementor_add_tests(LABELS ve_station LIBS telementor::ve_station Boost::headers TESTS
  scene_bus_test scene_view_test ve_station_test web_server_test)

# ve_feed: a stand-in HRTC (VeLinkServer + synthetic 1 kHz loop) for the station's own tests.
add_executable(ve_feed ve_feed.cpp)
target_link_libraries(ve_feed PRIVATE telementor::ve_link)
telementor_add_warnings(ve_feed)

# Real processes on 127.0.0.1: 2 stations + 1 late observer, kill/restart, ~10 s.
add_test(NAME ve_station_session_demo
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ve_session_demo.sh ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/session_demo)
set_tests_properties(ve_station_session_demo PROPERTIES LABELS "ve_station;integration" TIMEOUT 60
                     RUN_SERIAL TRUE)  # five processes at once; a timing test beside it measures them

# The DDS type's byte layout against eProsima's CDR encoder (fastcdr only, no Fast DDS headers).
telementor_add_test(ve_station_opaque_cdr_test
  SOURCES opaque_cdr_test.cpp ${PROJECT_SOURCE_DIR}/ve_station/src/dds/opaque_cdr.cpp LIBS fastcdr LABELS ve_station)
target_include_directories(ve_station_opaque_cdr_test PRIVATE ${PROJECT_SOURCE_DIR}/ve_station/src/dds)

# The page in Debian's headless chromium against `telementor pair --web` (~20 s; node and
# puppeteer-core from ve_station/web/node_modules). Real time (frames >= 30 Hz, a restart),
# so `timing`: the sanitizer trees leave it out. Exit 77 = skipped, with the reason printed.
find_program(NODE_EXECUTABLE node REQUIRED)
add_test(NAME ve_station_web_page
  COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/web_page_test.mjs ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/web_page)
set_tests_properties(ve_station_web_page PROPERTIES LABELS "ve_station;integration;timing" TIMEOUT 600
                     RUN_SERIAL TRUE SKIP_RETURN_CODE 77)
