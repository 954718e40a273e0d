# tools/: the sweep library's tests, and the CLI's own behaviour (spawning build/tools/telementor).
telementor_add_test(tools_sweep_test SOURCES sweep_test.cpp LIBS telementor::sweep)
telementor_add_test(tools_cli_errors_test SOURCES cli_errors_test.cpp)
add_dependencies(tools_cli_errors_test telementor hrtc ve_station)

# The components' includes point down the layers (tools/check_layers.py); and the checker
# itself catches an upward include (a fixture tree with one).
add_test(NAME Layers.IncludesPointDown COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/check_layers.py ${PROJECT_SOURCE_DIR})
add_test(NAME Layers.TheCheckerCatchesAnUpwardInclude
         COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/check_layers.py ${PROJECT_SOURCE_DIR}/tests/data/layers_violation)
set_tests_properties(Layers.IncludesPointDown PROPERTIES LABELS tools)
set_tests_properties(Layers.TheCheckerCatchesAnUpwardInclude PROPERTIES LABELS tools
                     PASS_REGULAR_EXPRESSION "netem must not include telementor/hrtc/")
