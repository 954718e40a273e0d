# Per-target warnings and sanitizers: never global flags.
function(telementor_add_warnings target)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    return()
  endif()
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(TELEMENTOR_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  telementor_add_sanitizers(${target})
endfunction()

# Sanitizer flags go on every telementor target (and test), compile and link, so a
# sanitized tree is consistent without touching CMAKE_CXX_FLAGS.
function(telementor_add_sanitizers target)
  if(TELEMENTOR_SANITIZE STREQUAL "address")
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
    # Code that must know (a memory bound under ASan's redzones and quarantine) asks this,
    # whichever compiler built the tree.
    target_compile_definitions(${target} PRIVATE TELEMENTOR_SANITIZE_ADDRESS=1)
  elseif(TELEMENTOR_SANITIZE STREQUAL "thread")
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  elseif(NOT TELEMENTOR_SANITIZE STREQUAL "")
    message(FATAL_ERROR "TELEMENTOR_SANITIZE must be '', 'address' or 'thread', not '${TELEMENTOR_SANITIZE}'")
  endif()
endfunction()

# A test executable from sources, linked to gtest_main and the given libraries,
# registered with CTest through gtest_discover_tests (one CTest entry per TEST).
# PROPERTIES: more CTest properties for every entry, e.g. PROPERTIES RUN_SERIAL TRUE.
function(telementor_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS;PROPERTIES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main GTest::gmock)
  telementor_add_test_flags(${name})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")  # tests/CMakeLists.txt: the shared PCH is clang-only
    target_precompile_headers(${name} REUSE_FROM telementor_test_pch)
  endif()
  # The allocation-counting tests replace the global operator new/delete, which the static
  # TSan runtime (clang) also defines; the test's own (first on the link line, malloc-based,
  # so TSan still sees every allocation) wins. The plain tree still catches real duplicates.
  if(TELEMENTOR_SANITIZE STREQUAL "thread")
    target_link_options(${name} PRIVATE -Wl,--allow-multiple-definition)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}" ${ARG_PROPERTIES})
endfunction()

# The compile flags every test's own code gets (tests/CMakeLists.txt builds its shared
# precompiled header with exactly these, so they must stay in one place).
function(telementor_add_test_flags name)
  telementor_add_warnings(${name})
  # Shared test helpers are included as "support/<name>.hpp".
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  # support/allocation_counter.hpp pairs a malloc-based operator new with free(); GCC's
  # middle-end check cannot see that through inlining (pragmas don't reach it there).
  target_compile_options(${name} PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-mismatched-new-delete>)
  target_compile_definitions(${name} PRIVATE
    TELEMENTOR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TELEMENTOR_BINARY_DIR="${PROJECT_BINARY_DIR}")
endfunction()

# One test executable per name in TESTS (<name>.cpp in the calling folder), each linked to LIBS
# and named <folder>_<name>. SERIAL: those among them that are timing-sensitive: RUN_SERIAL,
# and the label LABELS-serial (one label: gtest_discover_tests flattens a list; `ctest -L
# integration` still matches it).
function(telementor_add_tests)
  cmake_parse_arguments(ARG "" "" "TESTS;LIBS;LABELS;SERIAL" ${ARGN})
  get_filename_component(folder ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  foreach(name ${ARG_TESTS})
    set(src ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
    if(name IN_LIST ARG_SERIAL)
      telementor_add_test(${folder}_${name} SOURCES ${src} LIBS ${ARG_LIBS} LABELS "${ARG_LABELS}-serial"
                          PROPERTIES RUN_SERIAL TRUE)
    else()
      telementor_add_test(${folder}_${name} SOURCES ${src} LIBS ${ARG_LIBS} LABELS ${ARG_LABELS})
    endif()
  endforeach()
endfunction()
