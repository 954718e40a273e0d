#!/usr/bin/env bash
# Installs what is missing, configures with tests on, builds with all cores and runs every test.
#   tools/test.sh                    the normal tree (build/dev, or build/ci when CI=true: -Werror)
#   tools/test.sh --sanitize address ASan+UBSan tree (build/asan, clang; also holds the fuzzers)
#   tools/test.sh --sanitize thread  TSan tree (build/tsan, clang)
#   tools/test.sh --fuzz SECONDS     every libFuzzer harness for SECONDS each (tools/fuzz.sh)
# Extra arguments after -- go to ctest (e.g. -- -R predictor), or with --fuzz to tools/fuzz.sh
# (e.g. -- --jobs 2 link_decoder site_config).
# Under a sanitizer, tests labelled `timing` (real-time budgets a 2-20x slower sanitized build
# cannot keep; see tests/CMakeLists.txt) are left out; everything else runs.
# Prints one line with the wall and CPU (user+sys) time of the build and of the tests, then a
# line per failed test, and appends them to $TELEMENTOR_TIMING_FILE when that is set (.ci/run does).
set -euo pipefail
cd "$(dirname "$0")/.."

preset=dev
[ "${CI:-}" = "true" ] && preset=ci
fuzz_seconds=
extra_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize)
      case "${2:-}" in
        address) preset=asan ;;
        thread) preset=tsan ;;
        *) echo "test.sh: --sanitize takes 'address' or 'thread', not '${2:-}'" >&2; exit 2 ;;
      esac
      shift 2 ;;
    --fuzz)
      [[ "${2:-}" =~ ^[0-9]+$ ]] && [ "$2" -gt 0 ] || { echo "test.sh: --fuzz takes a positive number of seconds, not '${2:-}'" >&2; exit 2; }
      fuzz_seconds=$2; shift 2 ;;
    --) shift; extra_args=("$@"); break ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

tools/install-deps.sh
. tools/ccache-env.sh

# Runs "$@" and sets $wall_s and $cpu_s (user+sys of the command and everything it waited for;
# less sensitive than wall time to other load on a shared machine).
timed() {
  local t0 rc=0 before after
  before=$(cpu_ticks)
  t0=$(date +%s.%N)
  "$@" || rc=$?
  wall_s=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }')
  after=$(cpu_ticks)
  cpu_s=$(awk -v a="$before" -v b="$after" -v hz="$(getconf CLK_TCK)" 'BEGIN { printf "%.0f", (b - a) / hz }')
  return $rc
}
# user+sys clock ticks of this shell's waited-for children so far (fields 16 and 17 of stat).
cpu_ticks() {
  local stat
  read -r stat </proc/$$/stat
  set -- ${stat##*) }
  echo "$(( ${14} + ${15} ))"
}
report() {
  local line="test.sh: $1"
  echo "$line"
  if [ -n "${TELEMENTOR_TIMING_FILE:-}" ]; then echo "$line" >>"$TELEMENTOR_TIMING_FILE"; fi
}

if [ -n "$fuzz_seconds" ]; then
  timed tools/fuzz.sh --time "$fuzz_seconds" "${extra_args[@]}" && rc=0 || rc=$?
  report "$(printf 'fuzz:  build+fuzz %5.0f s wall, %5.0f s cpu; exit %d' "$wall_s" "$cpu_s" "$rc")"
  exit $rc
fi

ctest_args=(--output-on-failure -j "$(nproc)" --timeout 600)
case "$preset" in
  asan)
    # new_delete_type_mismatch=0: Fast DDS 2.9's own libfastrtps deletes a
    # StatisticsReaderImpl through a base of another size (inside the library, on every
    # participant teardown); the check cannot be limited to that library.
    export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:check_initialization_order=1:strict_init_order=1:new_delete_type_mismatch=0}"
    export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
    ctest_args+=(-LE timing) ;;
  tsan)
    # cmake/tsan.supp: reports inside Fast DDS 2.9 only (why in the file).
    export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/cmake/tsan.supp}"
    ctest_args+=(-LE 'timing|tsan_alloc') ;;
esac

cmake --preset "$preset" >/dev/null
build_rc=0
timed cmake --build --preset "$preset" -j "$(nproc)" || build_rc=$?
build_wall=$wall_s build_cpu=$cpu_s
if [ $build_rc -ne 0 ]; then
  report "$(printf '%-5s build %5.0f s wall, %5.0f s cpu; build FAILED' "$preset:" "$build_wall" "$build_cpu")"
  exit $build_rc
fi
cd "build/$preset"
rm -f Testing/Temporary/LastTestsFailed.log  # ctest leaves an old one in place when all pass
test_rc=0
timed ctest "${ctest_args[@]}" "${extra_args[@]}" || test_rc=$?
cd - >/dev/null
report "$(printf '%-5s build %5.0f s wall, %5.0f s cpu; tests %4.0f s wall, %5.0f s cpu; exit %d' \
  "$preset:" "$build_wall" "$build_cpu" "$wall_s" "$cpu_s" "$test_rc")"
# The failed tests' names go into the summary too: CI keeps only the tail of its output, and
# an earlier stage's "The following tests FAILED" is long scrolled away by then.
failed_log="build/$preset/Testing/Temporary/LastTestsFailed.log"
if [ $test_rc -ne 0 ] && [ -s "$failed_log" ]; then
  while IFS= read -r line; do
    report "       $preset FAILED: $line"
    # and what it said: gtest's failure blocks (from "file:line: Failure" to the blank line
    # after it) and the lines the test printed about its own retries, at most 30 lines each.
    awk -v name="${line#*:}" '
      $0 ~ "^[0-9]+/[0-9]+ Test: " && substr($0, index($0, ": ") + 2) == name { on = 1; next }
      on && /^<end of output>/ { exit }
      on && /: Failure$/ { block = 1 }
      on && (block || / run [0-9]+: |^run [0-9]+: /) { if (++n <= 30) print "         | " $0 }
      block && /^$/ { block = 0 }
    ' "build/$preset/Testing/Temporary/LastTest.log" | while IFS= read -r said; do report "$said"; done
  done <"$failed_log"
fi
exit $test_rc
