telementor_add_tests_in_folder(LIBS telementor::link LABELS hrtc)
