# Integration tests: real processes on 127.0.0.1 (hrtc, ve_station and the telementor CLI).
# Every one of them runs real 1 kHz servos (SCHED_FIFO when permitted) and times links in
# ms: two sessions at once on a 2-core machine starve each other's threads (a pair test next
# to another pair test saw 12 mm instead of 4 mm of tracking error). One at a time.
set(integration_tests
  channel_loopback_test clock_step_test faults_test flood_test link_down_test netns_test pair_test
  session_report_test ve_channel_test ve_pair_test)
telementor_add_tests(LABELS integration
  LIBS telementor::hrtc telementor::ve_link nlohmann_json::nlohmann_json
  TESTS ${integration_tests} SERIAL ${integration_tests})
# Start-up refusals only (no servo runs, a few seconds): not serialised with the sessions.
telementor_add_tests(LABELS integration LIBS telementor::hrtc TESTS not_a_file_test bad_input_test)
add_dependencies(integration_not_a_file_test hrtc telementor ve_station)
add_dependencies(integration_bad_input_test telementor)
# One 1.5 s live 6-DOF session (no network, one loop thread): its criteria are on the log,
# not on timing, so it runs beside the others.
telementor_add_tests(LABELS integration LIBS telementor::core nlohmann_json::nlohmann_json TESTS render_session_test)
add_dependencies(integration_render_session_test telementor)
# Each may spawn any of the programs.
foreach(name ${integration_tests})
  add_dependencies(integration_${name} hrtc telementor ve_station)
endforeach()
