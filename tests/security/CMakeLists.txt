# netem: the stack test puts the emulator below the authenticator, as the link does.
telementor_add_tests(LABELS security LIBS telementor::security telementor::netem TESTS
  allocation_test authenticated_transport_test authenticator_test key_file_test keygen_cli_test
  netem_stack_test replay_window_test)
# The CLI test runs the real telementor binary: build it first.
add_dependencies(security_keygen_cli_test telementor)
