telementor_add_tests(LABELS core LIBS telementor::core TESTS
  allow_list_test duration_test process_test thread_priority_test)
