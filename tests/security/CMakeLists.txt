# netem: the stack test puts the emulator below the authenticator, as the link does.
telementor_add_tests_in_folder(LIBS telementor::security telementor::netem LABELS security)
# The CLI test runs the real telementor binary: build it first.
if(TARGET telementor)
  add_dependencies(security_keygen_cli_test telementor)
endif()
