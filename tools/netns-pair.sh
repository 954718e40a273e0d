#!/usr/bin/env bash
# netns-pair.sh: a mentor and a trainee hrtc on two real network stacks on one host.
# Creates two network namespaces joined by a veth pair, runs the mentor in one and the
# trainee in the other on their own addresses for N seconds, prints both sites' stats and
# deletes the namespaces again (also on Ctrl-C or an error). Needs root and iproute2.
# tests/integration/netns_test.cpp does the same as a test.
set -euo pipefail

usage() {
  cat <<'EOF'
Usage: tools/netns-pair.sh [options] [-- extra hrtc arguments for both sites]

Runs a telementoring session between two network namespaces joined by a veth pair:
the mentor on MENTOR_ADDR in namespace <prefix>-m, the trainee on TRAINEE_ADDR in
<prefix>-t, for DURATION; then prints both sites' stats (JSON) and deletes the
namespaces. Needs root (ip netns add) and iproute2.

Options:
  -d, --duration D      session length with its unit, e.g. 10s or 500ms (default 10s)
  -b, --build DIR       build tree with hrtc/hrtc (default build/release, else build/dev,
                        else build/ci); or give the program with --hrtc
      --hrtc FILE       the hrtc executable
      --subnet A.B.C    the /24 for the veth pair (default 10.77.0: mentor .1, trainee .2)
      --port P          UDP port of both sites (default 47001)
      --netem PROFILE   egress emulator profile for both sites (tc-netem syntax, e.g.
                        "delay 20ms 2ms loss gemodel 1% 20%"); default none: the real stacks only
      --prefix NAME     namespace name prefix (default tm-pair)
      --out DIR         keep logs, per-tick CSVs and stats here (default: a temp dir, removed)
      --keep            keep the namespaces (for poking at them; delete with ip netns del)
  -h, --help            this help

Example:
  sudo tools/netns-pair.sh --duration 5s --netem "delay 30ms 5ms"
EOF
}

duration=10s
build=""
hrtc=""
subnet="10.77.0"
port=47001
netem=""
prefix="tm-pair"
out=""
keep=0
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -d|--duration) duration="$2"; shift 2 ;;
    -b|--build) build="$2"; shift 2 ;;
    --hrtc) hrtc="$2"; shift 2 ;;
    --subnet) subnet="$2"; shift 2 ;;
    --port) port="$2"; shift 2 ;;
    --netem) netem="$2"; shift 2 ;;
    --prefix) prefix="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) usage; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "netns-pair.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done

die() { echo "netns-pair.sh: $*" >&2; exit 2; }
# The project's one duration rule (core/duration.hpp): a unit is required.
if [[ "$duration" =~ ^([0-9]+([.][0-9]+)?)(ms|s|min)$ ]]; then
  case "${BASH_REMATCH[3]}" in
    ms) duration_s=$(awk -v v="${BASH_REMATCH[1]}" 'BEGIN { print v / 1000 }') ;;
    s) duration_s=${BASH_REMATCH[1]} ;;
    min) duration_s=$(awk -v v="${BASH_REMATCH[1]}" 'BEGIN { print v * 60 }') ;;
  esac
else
  die "--duration: expected a number with a unit, such as 10s, 500ms or 2min; got '$duration'"
fi
[[ "$port" =~ ^[0-9]+$ ]] && (( port > 0 && port < 65536 )) || die "--port: expected 1..65535, got '$port'"
[[ "$subnet" =~ ^[0-9]{1,3}\.[0-9]{1,3}\.[0-9]{1,3}$ ]] || die "--subnet: expected A.B.C (a /24), got '$subnet'"
[[ "$prefix" =~ ^[A-Za-z0-9_-]{1,20}$ ]] || die "--prefix: expected 1..20 letters, digits, '-' or '_'"
(( EUID == 0 )) || die "needs root (ip netns add); run with sudo"
command -v ip >/dev/null || die "no 'ip' command: install iproute2 (tools/install-deps.sh)"

root="$(cd "$(dirname "$0")/.." && pwd)"
if [[ -z "$hrtc" ]]; then
  for b in ${build:+"$build"} "$root/build/release" "$root/build/dev" "$root/build/ci"; do
    if [[ -x "$b/hrtc/hrtc" ]]; then hrtc="$b/hrtc/hrtc"; break; fi
  done
fi
[[ -n "$hrtc" && -x "$hrtc" ]] || die "no hrtc executable found: build it (cmake --build build/dev --target hrtc) or give --hrtc"

ns_m="$prefix-m"
ns_t="$prefix-t"
for ns in "$ns_m" "$ns_t"; do
  if ip netns list | awk '{print $1}' | grep -qx "$ns"; then
    die "namespace $ns exists already (another run, or --keep): ip netns del $ns"
  fi
done

own_out=0
if [[ -z "$out" ]]; then out="$(mktemp -d /tmp/netns-pair-XXXXXX)"; own_out=1; fi
mkdir -p "$out"

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  if (( keep == 0 )); then
    ip netns del "$ns_m" 2>/dev/null || true
    ip netns del "$ns_t" 2>/dev/null || true
  fi
  if (( own_out == 1 )); then rm -rf "$out"; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

ip netns add "$ns_m"
ip netns add "$ns_t"
ip link add veth-m netns "$ns_m" type veth peer name veth-t netns "$ns_t"
ip -n "$ns_m" addr add "$subnet.1/24" dev veth-m
ip -n "$ns_t" addr add "$subnet.2/24" dev veth-t
for ns in "$ns_m" "$ns_t"; do ip -n "$ns" link set lo up; done
ip -n "$ns_m" link set veth-m up
ip -n "$ns_t" link set veth-t up

am="$subnet.1:$port"
at="$subnet.2:$port"
site() {  # site ROLE NS LOCAL PEER
  local args=(--config "$root/configs/$1.yaml" --local "$3" --peer "$4" --ve-listen ""
              --position-log "$out/$1.csv" --stats-json "$out/$1.json")
  [[ -n "$netem" ]] && args+=(--netem "$netem")
  ip netns exec "$2" "$hrtc" "${args[@]}" "${extra[@]}" >"$out/$1.out" 2>&1 &
  pids+=($!)
}
echo "netns-pair: mentor $am (netns $ns_m) <-> trainee $at (netns $ns_t), ${duration}${netem:+, netem \"$netem\"}"
site trainee "$ns_t" "$at" "$am"
site mentor "$ns_m" "$am" "$at"
sleep "$duration_s"

# Mentor first, so the trainee sees the mentor's bye; then the trainee.
status=0
for i in 1 0; do
  kill -TERM "${pids[$i]}"
  if ! wait "${pids[$i]}"; then status=1; fi
done
pids=()
for role in mentor trainee; do
  echo "== $role ($([[ $role == mentor ]] && echo "$am" || echo "$at"))"
  sed 's/^/  /' "$out/$role.out"
  if [[ -s "$out/$role.json" ]]; then
    echo "  stats JSON: $(cat "$out/$role.json")"
  else
    echo "  (no stats: see the log above)"
    status=1
  fi
done
(( own_out == 0 )) && echo "netns-pair: logs, per-tick CSVs and stats in $out"
exit "$status"
