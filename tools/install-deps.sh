#!/usr/bin/env bash
# Installs, with apt-get, only the Debian packages telementor needs that are missing.
# Idempotent and quiet when everything is present. The one list of packages lives here.
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build pkg-config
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
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  SUDO=sudo
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
