telementor_add_tests_in_folder(LIBS telementor::hrtc LABELS hrtc)
