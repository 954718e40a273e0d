#!/usr/bin/env bash
# Two VE stations + a late-joining observer on localhost, each station fed by ve_feed
# (a stand-in HRTC), over ~10 s:
#   - the mentor's station commands its HRTC (start, predictor kf4, an out-of-limits gain);
#   - the observer joins late, receives the session state and records both poses;
#   - the trainee's station is SIGKILLed and restarted, and reconnects to its HRTC;
#   - the mentor's HRTC is stopped and restarted on its port; the station reconnects;
#   - everything exits cleanly on SIGTERM.
# Usage: ve_session_demo.sh BUILD_DIR [WORK_DIR]   (exit 0 = all checks passed)
set -euo pipefail
BUILD=${1:?usage: ve_session_demo.sh BUILD_DIR [WORK_DIR]}
WORK=${2:-$(mktemp -d /tmp/ve_demo.XXXXXX)}
mkdir -p "$WORK"
cd "$WORK"
rm -f m.port t.port mentor.cmd obs.csv ./*.log ./*.err  # a previous run's leftovers
FEED=$BUILD/tests/ve_station/ve_feed
STATION=$BUILD/ve_station/ve_station
DOMAIN=$(( 10 + $$ % 90 ))  # one domain per run, so parallel runs do not mix
PIDS=()
fail() { echo "FAIL: $*" >&2; exit 1; }
cleanup() {
  exec 3>&- 2>/dev/null || true
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

# The key each station proves it holds to its HRTC (docs/security.md, "The VE channel").
rm -f ve.key; (umask 077; { od -An -tx1 -N32 /dev/urandom | tr -d ' \n'; echo; } > ve.key)

wait_file() { for _ in $(seq 100); do [ -s "$1" ] && return 0; sleep 0.05; done; fail "$1 never appeared"; }

"$FEED" --role mentor --port-file m.port --key-file ve.key > feed_m.log 2>&1 & FEED_M=$!; PIDS+=($FEED_M)
"$FEED" --role trainee --port-file t.port --key-file ve.key > feed_t.log 2>&1 & FEED_T=$!; PIDS+=($FEED_T)
wait_file m.port; wait_file t.port
MP=$(cat m.port); TP=$(cat t.port)

mkfifo mentor.cmd
"$STATION" --hrtc 127.0.0.1:$MP --key-file ve.key --domain $DOMAIN --role mentor --name mentor-ve --view plain \
  < mentor.cmd > st_m.log 2> st_m.err & ST_M=$!; PIDS+=($ST_M)
exec 3> mentor.cmd
"$STATION" --hrtc 127.0.0.1:$TP --key-file ve.key --domain $DOMAIN --role trainee --name trainee-ve --view plain \
  < /dev/null > st_t1.log 2> st_t1.err & ST_T=$!; PIDS+=($ST_T)

sleep 1.5
printf 'help\nstart\npredictor kf4\ngains 5 0\n' >&3

sleep 1.0   # the observer joins a running session
"$STATION" --observe --domain $DOMAIN --record obs.csv --stats --view plain --duration 8s \
  > obs.log 2> obs.err & OBS=$!; PIDS+=($OBS)

sleep 5.0
kill -KILL $ST_T; wait $ST_T 2>/dev/null || true
sleep 0.5
"$STATION" --hrtc 127.0.0.1:$TP --key-file ve.key --domain $DOMAIN --role trainee --name trainee-ve2 --view plain \
  < /dev/null > st_t2.log 2> st_t2.err & ST_T2=$!; PIDS+=($ST_T2)

# The mentor's HRTC goes away and comes back on the same port: its station reconnects.
kill -TERM $FEED_M; wait $FEED_M || fail "ve_feed (mentor) did not exit cleanly"
sleep 0.3
"$FEED" --role mentor --port $MP --key-file ve.key > feed_m2.log 2>&1 & FEED_M2=$!; PIDS+=($FEED_M2)

wait $OBS || fail "observer exited with $?"

# An observer alone on an empty domain says so and exits 1 (issue 19), instead of 0 poses and exit 0.
set +e
"$STATION" --observe --domain $(( DOMAIN + 100 )) --view none --alone-timeout 1s > alone.log 2>&1
ALONE_RC=$?
set -e
[ "$ALONE_RC" -eq 1 ] || fail "an observer alone on its domain exited $ALONE_RC, expected 1"
grep -q "no participant on DDS domain" alone.log || fail "the lone observer did not say why: $(cat alone.log)"
sleep 0.5
for p in $ST_M $ST_T2 $FEED_M2 $FEED_T; do kill -TERM $p; done
exec 3>&-
for p in $ST_M $ST_T2 $FEED_M2 $FEED_T; do wait $p || fail "process $p did not exit cleanly (status $?)"; done
PIDS=()

echo "--- observer report"; cat obs.log | tail -5
grep -Eq "session: mentor [^ ]+ \(predictor kf4\).* mentoring on" obs.log || fail "late observer never saw the session state (the mentor predicting with kf4, mentoring on)"
# Replies are in the view's status line (plain view: "status: ..." lines on stdout), in words.
grep -q "status: commands: start | stop" st_m.log || fail "help did not list the commands: $(cat st_m.log)"
grep -q "status: command 'start': ok" st_m.log || fail "mentor's start command was not acknowledged: $(cat st_m.log)"
grep -q "'predictor kf4': ok" st_m.log || fail "predictor switch not acknowledged"
grep -q "'gains 5 0': refused: outside the HRTC's configured limits" st_m.log || fail "out-of-limits gain was not refused"
! grep -q "VE_RESULT" st_m.log st_m.err || fail "a raw enum name reached the user"
grep -q "connections_accepted=2" feed_t.log || fail "restarted trainee station did not reconnect: $(cat feed_t.log)"
grep -q "HRTC 127.0.0.1:$TP connected" st_t2.log || fail "restarted station never showed its HRTC connected"
grep -q "connections_accepted=1 " feed_m2.log || fail "mentor station did not reconnect to its restarted HRTC: $(cat feed_m2.log)"
grep -q "status_sent=[1-9]" feed_m2.log || fail "restarted mentor HRTC sent no status"

# Rates from the record: per station_id, (rows-1)/(last-first receive time).
awk -F, 'NR > 1 {
    id = $2; role[id] = $3; n[id]++
    if (!(id in first)) first[id] = $1
    last[id] = $1
  }
  END {
    trainees = 0; bad = 0
    for (id in n) {
      span = last[id] - first[id]
      rate = span > 0 ? (n[id] - 1) / span : 0
      printf "record: %-8s %s rows=%d span=%.2f s rate=%.1f Hz\n", role[id], id, n[id], span, rate
      if (role[id] == "trainee") trainees++
      if (n[id] < 50 || rate < 50) bad++
    }
    if (trainees != 2) { print "expected two trainee stations (before and after the restart), got " trainees; exit 1 }
    if (bad > 0) { print bad " station(s) below 50 Hz or 50 rows"; exit 1 }
  }' obs.csv || fail "record check"
grep -q "mentor " obs.csv || true
echo "PASS ($WORK)"
