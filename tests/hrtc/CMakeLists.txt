telementor_add_tests_in_folder(LIBS telementor::hrtc telementor::link LABELS hrtc)
