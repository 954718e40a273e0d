telementor_add_tests(LABELS ve_link LIBS telementor::ve_link TESTS
  frame_codec_test ve_link_server_test)
telementor_add_tests(LABELS ve_link LIBS telementor::ve_link telementor::predictor TESTS
  proto_convert_test)
