# tools/: the sweep library's tests, and the CLI's own behaviour (spawning build/tools/telementor).
telementor_add_test(tools_sweep_test SOURCES sweep_test.cpp LIBS telementor::sweep)
telementor_add_test(tools_cli_errors_test SOURCES cli_errors_test.cpp)
add_dependencies(tools_cli_errors_test telementor hrtc)
