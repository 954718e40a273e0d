#!/usr/bin/env bash
# DDS pose latency, station -> observer, on loopback: two ve_feed HRTCs at RATE Hz, two
# stations publishing every status as a pose, one observer printing --stats (p50/p99/max
# per station, rate, time to first pose / session entry). Not a test: figures only.
# Usage: ve_latency.sh BUILD_DIR [RATE_HZ=100] [SECONDS=30] [DOMAIN=77]
set -euo pipefail
BUILD=${1:?usage: ve_latency.sh BUILD_DIR [RATE_HZ] [SECONDS] [DOMAIN]}
RATE=${2:-100}; DUR=${3:-30}; DOMAIN=${4:-77}
WORK=$(mktemp -d /tmp/ve_latency.XXXXXX)
PIDS=()
# The key each station proves it holds to its HRTC (docs/security.md, "The VE channel").
(umask 077; { od -An -tx1 -N32 /dev/urandom | tr -d ' \n'; echo; } > "$WORK/ve.key")
trap 'for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$WORK"' EXIT
for role in mentor trainee; do
  "$BUILD/tests/ve_station/ve_feed" --role $role --rate-hz "$RATE" --port-file "$WORK/$role.port" --key-file "$WORK/ve.key" > /dev/null & PIDS+=($!)
done
for _ in $(seq 100); do [ -s "$WORK/mentor.port" ] && [ -s "$WORK/trainee.port" ] && break; sleep 0.05; done
for role in mentor trainee; do
  "$BUILD/ve_station/ve_station" --hrtc "127.0.0.1:$(cat "$WORK/$role.port")" --domain "$DOMAIN" --role $role --key-file "$WORK/ve.key" \
    --view none < /dev/null & PIDS+=($!)
done
sleep 1
echo "pose rate $RATE Hz, $DUR s, domain $DOMAIN, load: $(cut -d' ' -f1-3 /proc/loadavg)"
"$BUILD/ve_station/ve_station" --observe --domain "$DOMAIN" --view none --stats --duration "${DUR}s"
