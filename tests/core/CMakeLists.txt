telementor_add_tests(LABELS core LIBS telementor::core TESTS
  allow_list_test doorbell_test duration_test histogram_test memory_transport_test process_test
  regular_file_test thread_priority_test)
