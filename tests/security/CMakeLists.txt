# netem: the stack test puts the emulator below the authenticator, as the link does.
telementor_add_tests_in_folder(LIBS telementor::security telementor::netem LABELS security)
