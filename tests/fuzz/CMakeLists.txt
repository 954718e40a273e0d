# tests/fuzz/: libFuzzer harnesses. Each fuzz_<name>.cpp defines LLVMFuzzerTestOneInput and
# has a seed corpus in corpus/<name>/ (small files, committed).
#
#   TELEMENTOR_BUILD_FUZZERS=ON (clang++ only; the asan preset, build/asan, is configured this
#     way, so one ASan+UBSan tree serves the tests and tools/fuzz.sh):
#     fuzz_<name> is a libFuzzer binary (-fsanitize=fuzzer,address,undefined) and the
#     libraries it exercises get -fsanitize=fuzzer-no-link for coverage feedback; the CTest
#     test fuzz.<name> runs it once over each seed file.
#   otherwise (the normal gcc build):
#     fuzz_<name>_replay replays corpus/<name>/ through the same entry point as a CTest test
#     (fuzz.<name>), so the harnesses build and run on every CI pass and cannot rot.
option(TELEMENTOR_BUILD_FUZZERS "Build tests/fuzz harnesses as libFuzzer binaries (clang++)" OFF)

if(TELEMENTOR_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TELEMENTOR_BUILD_FUZZERS needs clang++ (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}; "
                        "use tools/fuzz.sh, which configures build/fuzz with CMAKE_CXX_COMPILER=clang++")
  endif()
  if(NOT TELEMENTOR_SANITIZE STREQUAL "address")
    message(FATAL_ERROR "TELEMENTOR_BUILD_FUZZERS needs TELEMENTOR_SANITIZE=address so the code under test "
                        "is checked by ASan+UBSan too (tools/fuzz.sh sets it)")
  endif()
  add_custom_target(fuzzers)
endif()

set(TELEMENTOR_FUZZERS "" CACHE INTERNAL "")

# telementor_add_fuzzer(<name> LIBS <libraries>): fuzz_<name>.cpp + corpus/<name>/.
function(telementor_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(NOT EXISTS ${corpus})
    message(FATAL_ERROR "fuzzer '${name}' has no seed corpus folder ${corpus}")
  endif()
  if(TELEMENTOR_BUILD_FUZZERS)
    add_executable(fuzz_${name} ${src})
    target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS})
    telementor_add_warnings(fuzz_${name})
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    foreach(lib ${ARG_LIBS})
      # Coverage feedback inside the code under test, not only in the harness.
      string(REPLACE "telementor::" "telementor_" real ${lib})
      target_compile_options(${real} PRIVATE -fsanitize=fuzzer-no-link)
    endforeach()
    add_dependencies(fuzzers fuzz_${name})
    # The same regression test as the replay build: with -runs=0 libFuzzer runs each seed of
    # the folder once and stops before it would mutate (or write) anything.
    add_test(NAME fuzz.${name} COMMAND fuzz_${name} -runs=0 ${corpus})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 120)
  else()
    add_executable(fuzz_${name}_replay ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_link_libraries(fuzz_${name}_replay PRIVATE ${ARG_LIBS})
    telementor_add_warnings(fuzz_${name}_replay)
    add_test(NAME fuzz.${name} COMMAND fuzz_${name}_replay ${corpus})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 120)
  endif()
  set(TELEMENTOR_FUZZERS ${TELEMENTOR_FUZZERS} ${name} CACHE INTERNAL "")
endfunction()

# The security layer: everything an attacker on the UDP link or a local user controls.
telementor_add_fuzzer(authenticator_open LIBS telementor::security)
telementor_add_fuzzer(replay_window LIBS telementor::security)
telementor_add_fuzzer(key_text LIBS telementor::security)
telementor_add_fuzzer(ip_network LIBS telementor::core)

# Decoders of the other components.
telementor_add_fuzzer(link_decoder LIBS telementor::link)
telementor_add_fuzzer(ve_frame_decoder LIBS telementor::ve_link)
telementor_add_fuzzer(site_config LIBS telementor::hrtc)
telementor_add_fuzzer(netem_config LIBS telementor::netem)

# tools/fuzz.sh reads the list of fuzzers from here.
list(JOIN TELEMENTOR_FUZZERS "\n" fuzzer_lines)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/fuzzers.txt "${fuzzer_lines}\n")
