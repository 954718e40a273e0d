telementor_add_tests(LABELS hrtc LIBS telementor::hrtc TESTS
  config_network_auth_test config_test config_ve_test controller_test controller_ve_test
  device_test hand_test report_test servo_alloc_test servo_test simulated_pair_test site_test)
