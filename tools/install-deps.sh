#!/usr/bin/env bash
# Installs, with apt-get, only the Debian packages telementor needs that are missing.
# Idempotent and quiet when everything is present. The one list of packages lives here.
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build pkg-config ccache
  # core libraries
  libeigen3-dev libboost-dev libprotobuf-dev protobuf-compiler libfastrtps-dev
  # well-kept helpers
  libcli11-dev libyaml-cpp-dev libspdlog-dev libsodium-dev nlohmann-json3-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # sanitizers and fuzzing (clang + its runtime)
  clang libclang-rt-14-dev
  # plots of sweeps, network namespaces for the two-host test
  python3 python3-matplotlib python3-numpy iproute2
  # the browser the VE station's web-page tests drive headless
  chromium
)
# node and npm for the page's npm packages (npm ci below): Debian's nodejs and npm where no
# node/npm is on PATH; a machine with NodeSource's nodejs (npm inside it) keeps that one, as
# Debian's npm would conflict with it.
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  PACKAGES+=(nodejs npm)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# The page's npm packages (three.js, puppeteer-core), pinned in package-lock.json: npm ci
# whenever node_modules is older than the lock (or missing). Needs node and npm, so after apt.
npm_ci() {
  local dir
  dir="$(cd "$(dirname "$0")/.." && pwd)/ve_station/web"
  if [ ! -f "$dir/node_modules/.package-lock.json" ] || [ "$dir/package-lock.json" -nt "$dir/node_modules/.package-lock.json" ]; then
    echo "install-deps: npm ci in ve_station/web"
    (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  npm_ci
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  SUDO=sudo
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
npm_ci
echo "install-deps: done"
