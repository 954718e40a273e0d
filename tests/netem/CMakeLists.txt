telementor_add_tests(LABELS netem LIBS telementor::netem TESTS
  config_test distribution_test statistics_test transport_test)
