telementor_add_tests_in_folder(LIBS telementor::netem LABELS netem)
