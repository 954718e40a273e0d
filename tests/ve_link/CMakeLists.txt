telementor_add_tests(LABELS ve_link LIBS telementor::ve_link TESTS
  frame_codec_test proto_convert_test ve_link_client_test ve_link_server_test)
