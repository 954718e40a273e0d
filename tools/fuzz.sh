#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tests/fuzz in the ASan+UBSan tree (the asan preset,
# build/asan, clang) and runs each for a while, starting from its committed seed corpus.
#   tools/fuzz.sh                          every fuzzer, 60 s each, one at a time
#   tools/fuzz.sh --time 300 key_text      one fuzzer, 5 min
#   tools/fuzz.sh --jobs 2 a b c           a, b and c, two running at once (one core each)
#   tools/fuzz.sh --list                   the fuzzers this tree has
# Per run: -rss_limit_mb=2048 and -malloc_limit_mb=2048 (bounded memory: exceeding it is a
# finding), -timeout=10 (s per input), leak detection on (ASan's LeakSanitizer).
# New inputs go to build/asan/fuzz/corpus/<name>/ (the committed seeds are never modified);
# crashes, leaks, timeouts and OOMs to build/asan/fuzz/artifacts/<name>/. Prints execs/s and
# total execs per fuzzer. Exit status non-zero if any fuzzer found anything (a crash, a leak,
# a sanitizer report, an OOM, a timeout) or failed to run.
# To keep a finding as a regression test, minimise it (fuzz_<name> -minimize_crash=1 FILE),
# fix the bug, and commit the input into tests/fuzz/corpus/<name>/.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=60
jobs=1
list_only=false
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --time)
      [[ "${2:-}" =~ ^[0-9]+$ ]] && [ "$2" -gt 0 ] || { echo "fuzz.sh: --time takes a positive number of seconds, not '${2:-}'" >&2; exit 2; }
      seconds=$2; shift 2 ;;
    --jobs)
      [[ "${2:-}" =~ ^[0-9]+$ ]] && [ "$2" -gt 0 ] || { echo "fuzz.sh: --jobs takes a positive number, not '${2:-}'" >&2; exit 2; }
      jobs=$2; shift 2 ;;
    --list) list_only=true; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done

command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (tools/install-deps.sh installs it)" >&2; exit 2; }

preset=asan
build=build/$preset
cmake --preset "$preset" >/dev/null
mapfile -t known < <(grep -v '^$' "$build/tests/fuzz/fuzzers.txt")
if $list_only; then printf '%s\n' "${known[@]}"; exit 0; fi
[ ${#targets[@]} -eq 0 ] && targets=("${known[@]}")
for t in "${targets[@]}"; do
  printf '%s\n' "${known[@]}" | grep -qx "$t" || { echo "fuzz.sh: no fuzzer '$t' (have: ${known[*]})" >&2; exit 2; }
done

build_targets=()
for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
cmake --build "$build" --target "${build_targets[@]}" -j "${FUZZ_BUILD_JOBS:-$(nproc)}"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
out=$build/fuzz

# One fuzzer: its log in $out/logs/<name>.log, its one-line result in $out/logs/<name>.result.
run_one() {
  local t=$1
  local bin="$build/tests/fuzz/fuzz_$t" seeds="tests/fuzz/corpus/$t"
  local corpus="$out/corpus/$t" artifacts="$out/artifacts/$t" log="$out/logs/$t.log"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  # Only this run's findings count; older ones stay in the folder for inspection.
  local marker="$artifacts/.run-start"
  touch "$marker"
  echo "fuzz.sh: $t for ${seconds}s (log $log)"
  local rc=0
  "$bin" "$corpus" "$seeds" \
    -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
    -detect_leaks=1 -print_final_stats=1 -artifact_prefix="$artifacts/" >"$log" 2>&1 || rc=$?
  local execs rate cov found verdict=ok
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | cut -d' ' -f2)
  found=$(find "$artifacts" -type f -newer "$marker" | wc -l)
  # A sanitizer report that did not stop the process still counts.
  local reports
  reports=$(grep -cE 'runtime error:|ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|libFuzzer)' "$log" || true)
  if [ "$rc" -ne 0 ] || [ "$found" -ne 0 ] || [ "$reports" -ne 0 ]; then
    verdict="FAILED (exit $rc, $found artifact(s) in $artifacts, $reports report(s) in $log)"
    grep -E 'ERROR|FUZZ_CHECK|SUMMARY|deadly signal|runtime error' "$log" | head -5 | sed "s/^/fuzz.sh: $t: /" >&2 || true
  fi
  printf '%-20s %10s execs/s %12s execs  cov %6s  %s\n' "$t" "${rate:-?}" "${execs:-?}" "${cov:-?}" "$verdict" \
    >"$out/logs/$t.result"
}

mkdir -p "$out/logs"
for t in "${targets[@]}"; do rm -f "$out/logs/$t.result"; done
running=0
for t in "${targets[@]}"; do
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
  run_one "$t" &
  running=$((running + 1))
done
wait

status=0
echo
echo "fuzz.sh: ${seconds}s per fuzzer, $jobs at a time, $(clang++ --version | head -1)"
for t in "${targets[@]}"; do
  if [ -f "$out/logs/$t.result" ]; then
    cat "$out/logs/$t.result"
    if [ -n "${TELEMENTOR_TIMING_FILE:-}" ]; then sed "s/^/fuzz.sh: ${seconds}s /" "$out/logs/$t.result" >>"$TELEMENTOR_TIMING_FILE"; fi
    grep -q ' ok$' "$out/logs/$t.result" || status=1
  else
    echo "$t: FAILED (did not run, see $out/logs/$t.log)"
    status=1
  fi
done
exit $status
