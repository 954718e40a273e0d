telementor_add_tests(LABELS rendering LIBS telementor::rendering TESTS
  identification_test live_session_test model_test renderer_alloc_test renderer_test study_test)
