telementor_add_tests(LABELS predictor LIBS telementor::predictor TESTS
  csv_test estimation_test imm_test kalman_test least_squares_test method_selector_test models_test realtime_test
  remote_predictor_test sensor_test trajectory_test ud_test)
