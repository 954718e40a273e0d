telementor_add_tests_in_folder(LIBS telementor::security LABELS security)
