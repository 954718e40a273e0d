# Link-layer tests need only telementor::ve_link; DDS tests also telementor::ve.
telementor_add_test(ve_station_frame_codec_test SOURCES frame_codec_test.cpp LIBS telementor::ve_link LABELS ve_station)
telementor_add_test(ve_station_ve_link_server_test SOURCES ve_link_server_test.cpp LIBS telementor::ve_link LABELS ve_station)
if(TARGET telementor_ve AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/scene_bus_test.cpp)
  telementor_add_test(ve_station_scene_bus_test SOURCES scene_bus_test.cpp LIBS telementor::ve LABELS ve_station)
endif()
