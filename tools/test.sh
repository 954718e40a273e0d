#!/usr/bin/env bash
# Installs what is missing, configures with tests on, builds with all cores and runs every test.
#   tools/test.sh                    the normal tree (build/dev, or build/ci when CI=true: -Werror)
#   tools/test.sh --sanitize address ASan+UBSan tree (build/asan)
#   tools/test.sh --sanitize thread  TSan tree (build/tsan)
# Extra arguments after -- go to ctest (e.g. -- -R predictor).
set -euo pipefail
cd "$(dirname "$0")/.."

preset=dev
[ "${CI:-}" = "true" ] && preset=ci
ctest_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize)
      case "${2:-}" in
        address) preset=asan ;;
        thread) preset=tsan ;;
        *) echo "test.sh: --sanitize takes 'address' or 'thread', not '${2:-}'" >&2; exit 2 ;;
      esac
      shift 2 ;;
    --) shift; ctest_args=("$@"); break ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

tools/install-deps.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
cd "build/$preset"
exec ctest --output-on-failure -j "$(nproc)" --timeout 600 "${ctest_args[@]}"
