include(GoogleTest)

# Under clang (the sanitizer trees), every test executable reuses one precompiled header
# of GoogleTest, GoogleMock and Eigen: their parse was ~2 s of each of ~70 test files (the
# ASan tree's tests: 670 s of CPU without it, 410 s with it). The PCH target is built with
# exactly the flags telementor_add_test gives a test: clang refuses a PCH built otherwise.
# Not under GCC 12: in two clean CI runs its test objects took 450 s without and 443 s with
# the PCH (loading its 160 MB .gch costs about what it saves), and through it GCC 12's known
# std::string false positives (-Warray-bounds, -Wstringop-overflow) fail -Werror.
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_library(telementor_test_pch OBJECT support/pch.cpp)
  target_link_libraries(telementor_test_pch PRIVATE GTest::gtest GTest::gmock Eigen3::Eigen)
  telementor_add_test_flags(telementor_test_pch)
  target_precompile_headers(telementor_test_pch PRIVATE
    <gtest/gtest.h> <gmock/gmock.h> <Eigen/Dense> <chrono> <cmath> <string> <vector>)
endif()

# Tests mirror the components: tests/<component>/, plus tests/integration/ (real processes)
# and tests/fuzz/ (libFuzzer harnesses).
set(TELEMENTOR_ALL_TEST_DIRS core predictor netem security link ve_link rendering hrtc ve_station tools integration fuzz)
# The TSan tree builds only the tests of code that runs threads (CMakePresets.json, tsan):
# the pure computations (estimation, the emulator's model, the MAC, the decoders' seeds)
# have no thread of their own to race, and run under ASan+UBSan and the plain tree. The
# threaded binaries they are part of (hrtc, ve_station) still run under TSan in
# tests/integration.
set(TELEMENTOR_TEST_DIRS "${TELEMENTOR_ALL_TEST_DIRS}" CACHE STRING "Test folders to build (a subset of tests/)")
foreach(dir ${TELEMENTOR_TEST_DIRS})
  if(NOT dir IN_LIST TELEMENTOR_ALL_TEST_DIRS)
    message(FATAL_ERROR "TELEMENTOR_TEST_DIRS: no test folder tests/${dir} (known: ${TELEMENTOR_ALL_TEST_DIRS})")
  endif()
  add_subdirectory(${dir})
endforeach()

# The `timing` label: tests whose pass criterion is a real-time budget on this machine (late
# packets, link uptime of real processes). A sanitized build runs 2-20x slower, so
# tools/test.sh --sanitize leaves these out (ctest -LE timing); the plain tree runs them.
# Listed here by CTest name, since one gtest executable holds timed and untimed tests.
# The `tsan_alloc` label: a test that counts allocations through its own operator new and
# checks the counter works; in the TSan tree (clang, linked with the TSan runtime's own
# operator new, see cmake/TelementorWarnings.cmake) that self-check counts 0 for a `new int`,
# so the count proves nothing there and --sanitize thread leaves it out (the plain and ASan
# trees run it).
set(TELEMENTOR_TIMING_TESTS
  tools timing Sweep.LoopbackAgreesWithOffline                 # within 10 % of offline, late < sent/4, 4 s of real time
  integration timing VePair.ObserverRecordsBothSitesAndAKilledStationComesBackWhileTheHrtcsServo  # >= 90 % uptime
  # Under TSan (5-15x slower) these missed their real-time budgets in CI with no race
  # reported: playout p99 2.5 ms > 1 ms, a link down at the end, outage timings.
  integration timing ChannelLoopback.ImpairedLinkPlaysOutAtConstantDelayWithEveryPacketAccounted  # playout p99 <= 1 ms
  integration timing "By1s/ClockStep.TheMentorsClockSteppedMidSessionAndTheLinkRecovers/Forward  # GetParam() = 1"
  integration timing "By1s/ClockStep.TheMentorsClockSteppedMidSessionAndTheLinkRecovers/Back  # GetParam() = -1"
  integration timing SessionReport.PairWritesPicturesAndReportReproducesItsRmse  # link up >= 90 %
  integration timing Faults.PeerKilledAndRestarted              # down within M*T_s + T_d^max + 1 ms
  integration timing Faults.FiveSecondBlackout                  # outage lengths in ms
  integration timing Faults.GilbertElliottBurstsOfThirtyPercent # link up >= 97 % of ticks
  ve_station timing WebServer.APageThatStopsReadingHasFramesDroppedThenIsClosedAndOthersGoOn  # > 200 frames in 3 s
  ve_station timing WebServer.NewsGoesOutAtOnceButNeverFasterThanTheFrameRate  # news-to-frame median < 8 ms
  # Issue 19: each refusal of a file that is not a file within 1 s of the program's start.
  integration timing NotAFile.AsTheConfig
  integration timing NotAFile.AsTheKeyFile
  integration timing NotAFile.AsANetemTraceOrDistribution
  integration timing NotAFile.AsACsvInput
  hrtc tsan_alloc ServoAlloc.TenThousandTicksAllocateNothing
  rendering tsan_alloc RenderingAlloc.TenThousandTicksOfEveryMethodAllocateNothing
  rendering tsan_alloc RenderingAlloc.TenThousandLiveSessionTicksAllocateNothing
)
set(timing_dirs)
while(TELEMENTOR_TIMING_TESTS)
  list(POP_FRONT TELEMENTOR_TIMING_TESTS dir label test)
  if(NOT dir IN_LIST TELEMENTOR_TEST_DIRS)
    continue()
  endif()
  list(APPEND timing_dirs ${dir})
  # (CTest's script mode: set_tests_properties only; an unknown name is ignored.)
  # A timing test runs alone: next to a session of real 1 kHz servos on 2 cores it
  # measures the neighbour (CI saw the loopback sweep 25 % off beside the VE demo).
  set(serial "")
  if(label STREQUAL "timing")
    set(serial " RUN_SERIAL TRUE")
  endif()
  string(APPEND timing_${dir} "set_tests_properties(\"${test}\" PROPERTIES LABELS \"${dir};${label}\"${serial})\n")
endwhile()
list(REMOVE_DUPLICATES timing_dirs)
foreach(dir ${timing_dirs})
  # Runs after the folder's gtest_discover_tests scripts, so the tests exist by then.
  set(script ${CMAKE_CURRENT_BINARY_DIR}/${dir}/timing_labels.cmake)
  file(WRITE ${script} "${timing_${dir}}")
  set_property(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir} APPEND PROPERTY TEST_INCLUDE_FILES ${script})
endforeach()
