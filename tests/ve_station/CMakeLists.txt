# Link-layer tests need only telementor::ve_link; DDS tests also telementor::ve.
telementor_add_test(ve_station_frame_codec_test SOURCES frame_codec_test.cpp LIBS telementor::ve_link LABELS ve_station)
telementor_add_test(ve_station_ve_link_server_test SOURCES ve_link_server_test.cpp LIBS telementor::ve_link LABELS ve_station)
telementor_add_test(ve_station_proto_convert_test SOURCES proto_convert_test.cpp LIBS telementor::ve_link telementor::predictor
                    LABELS ve_station)
if(TARGET telementor_ve AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/scene_bus_test.cpp)
  telementor_add_test(ve_station_scene_bus_test SOURCES scene_bus_test.cpp LIBS telementor::ve LABELS ve_station)
  telementor_add_test(ve_station_scene_view_test SOURCES scene_view_test.cpp LIBS telementor::ve LABELS ve_station)
  telementor_add_test(ve_station_ve_station_test SOURCES ve_station_test.cpp LIBS telementor::ve LABELS ve_station)
endif()

# ve_feed: a stand-in HRTC (VeLinkServer + synthetic 1 kHz loop) until the real hrtc lands.
add_executable(ve_feed ve_feed.cpp)
target_link_libraries(ve_feed PRIVATE telementor::ve_link)
telementor_add_warnings(ve_feed)

# Real processes on 127.0.0.1: 2 stations + 1 late observer, kill/restart, ~10 s.
if(TARGET ve_station)
  add_test(NAME ve_station_session_demo
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ve_session_demo.sh ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/session_demo)
  set_tests_properties(ve_station_session_demo PROPERTIES LABELS "ve_station;integration" TIMEOUT 60
                       RUN_SERIAL TRUE)  # five processes at once; a timing test beside it measures them
endif()

# The DDS type's byte layout against eProsima's CDR encoder (fastcdr only, no Fast DDS headers).
if(TARGET telementor_ve)
  telementor_add_test(ve_station_opaque_cdr_test
    SOURCES opaque_cdr_test.cpp ${PROJECT_SOURCE_DIR}/ve_station/src/dds/opaque_cdr.cpp LIBS fastcdr LABELS ve_station)
  target_include_directories(ve_station_opaque_cdr_test PRIVATE ${PROJECT_SOURCE_DIR}/ve_station/src/dds)
endif()
