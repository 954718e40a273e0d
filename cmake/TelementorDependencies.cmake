# Every outside package telementor builds on, found once, here, at configure time. A missing
# one stops the configure with the Debian package that provides it (tools/install-deps.sh
# installs them all). A macro, not a function, so each package's variables reach the caller.
macro(telementor_require package debian)
  find_package(${package} ${ARGN} QUIET)
  if(NOT ${package}_FOUND)
    message(FATAL_ERROR "telementor needs ${package} ${ARGN}: install the Debian package '${debian}' "
                        "(tools/install-deps.sh installs every dependency)")
  endif()
endmacro()

telementor_require(Threads "libc6-dev")
telementor_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
telementor_require(Boost libboost-dev 1.74)
telementor_require(Protobuf "libprotobuf-dev protobuf-compiler" 3.21)
telementor_require(yaml-cpp libyaml-cpp-dev)
telementor_require(CLI11 libcli11-dev 2)
telementor_require(nlohmann_json nlohmann-json3-dev 3)
telementor_require(fastcdr libfastrtps-dev)
telementor_require(fastrtps libfastrtps-dev 2.9)
telementor_require(PkgConfig pkg-config)
pkg_check_modules(SODIUM QUIET IMPORTED_TARGET GLOBAL libsodium)
if(NOT SODIUM_FOUND)
  message(FATAL_ERROR "telementor needs libsodium: install the Debian package 'libsodium-dev' "
                      "(tools/install-deps.sh installs every dependency)")
endif()
if(TELEMENTOR_BUILD_BENCH)
  telementor_require(benchmark libbenchmark-dev)
endif()
if(TELEMENTOR_BUILD_TESTS)
  telementor_require(GTest "libgtest-dev libgmock-dev")
endif()
