#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tests/fuzz with clang (ASan+UBSan) in build/fuzz and runs
# each for a while, starting from its committed seed corpus.
#   tools/fuzz.sh                      every fuzzer, 60 s each
#   tools/fuzz.sh --time 300 key_text  one fuzzer, 5 min
#   tools/fuzz.sh --list               the fuzzers this tree has
# Per run: -rss_limit_mb=2048, -malloc_limit_mb=2048, -timeout=10 (s per input).
# New inputs go to build/fuzz/corpus/<name>/ (the committed seeds are never modified);
# crashes, leaks, timeouts and OOMs to build/fuzz/artifacts/<name>/. Prints execs/s and total
# execs per fuzzer. Exit status non-zero if any fuzzer found anything or failed to run.
# To keep a finding as a regression test, minimise it (fuzz_<name> -minimize_crash=1 FILE),
# fix the bug, and commit the input into tests/fuzz/corpus/<name>/.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=60
list_only=false
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --time)
      [[ "${2:-}" =~ ^[0-9]+$ ]] && [ "$2" -gt 0 ] || { echo "fuzz.sh: --time takes a positive number of seconds, not '${2:-}'" >&2; exit 2; }
      seconds=$2; shift 2 ;;
    --list) list_only=true; shift ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done

command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (tools/install-deps.sh installs it)" >&2; exit 2; }

build=build/fuzz
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -G Ninja \
    -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DTELEMENTOR_BUILD_FUZZERS=ON \
    -DTELEMENTOR_SANITIZE=address \
    -DTELEMENTOR_BUILD_BENCH=OFF \
    -DTELEMENTOR_BUILD_TESTS=ON >/dev/null
else
  cmake "$build" >/dev/null
fi
mapfile -t known < <(grep -v '^$' "$build/tests/fuzz/fuzzers.txt")
if $list_only; then printf '%s\n' "${known[@]}"; exit 0; fi
[ ${#targets[@]} -eq 0 ] && targets=("${known[@]}")
for t in "${targets[@]}"; do
  printf '%s\n' "${known[@]}" | grep -qx "$t" || { echo "fuzz.sh: no fuzzer '$t' (have: ${known[*]})" >&2; exit 2; }
done

build_targets=()
for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
cmake --build "$build" --target "${build_targets[@]}" -j "${FUZZ_JOBS:-2}"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
status=0
summary=()
for t in "${targets[@]}"; do
  bin="$build/tests/fuzz/fuzz_$t"
  seeds="tests/fuzz/corpus/$t"
  corpus="$build/corpus/$t"
  artifacts="$build/artifacts/$t"
  log="$build/logs/$t.log"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  # Only this run's findings count; older ones stay in the folder for inspection.
  marker="$artifacts/.run-start"
  touch "$marker"
  echo "fuzz.sh: $t for ${seconds}s (log $log)"
  set +e
  "$bin" "$corpus" "$seeds" \
    -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | cut -d' ' -f2)
  found=$(find "$artifacts" -type f -newer "$marker" | wc -l)
  verdict=ok
  if [ $rc -ne 0 ] || [ "$found" -ne 0 ]; then
    verdict="FAILED (exit $rc, $found artifact(s) in $artifacts)"
    status=1
    grep -E 'ERROR|FUZZ_CHECK|SUMMARY|deadly signal' "$log" | head -5 >&2 || true
  fi
  summary+=("$(printf '%-22s %12s execs/s %14s execs  cov %6s  %s' "$t" "${rate:-?}" "${execs:-?}" "${cov:-?}" "$verdict")")
done
echo
echo "fuzz.sh: ${seconds}s per fuzzer, $(clang++ --version | head -1)"
printf '%s\n' "${summary[@]}"
exit $status
