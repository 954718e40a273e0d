# telementor hrtc: the MENTOR site. Run: hrtc --config configs/mentor.yaml
# Every key is optional: the value shown is the default unless marked "differs".
# Units are in the key names (mm, s, N, Hz). A wrong key, type or range stops the
# program with file:line:column and the key.

role: mentor              # mentor | trainee                                     (default mentor)
name: mentor              # label in logs and stats                              (default: the role)
duration_s: 0             # stop by itself after this many seconds; 0 = until SIGINT/SIGTERM

network:
  local: 127.0.0.1:47001  # UDP address this site's haptic channel binds
  peer: 127.0.0.1:47002   # the other site's haptic channel
  ve_listen: 127.0.0.1:0  # TCP address the local VE station connects to (the HRTC is the server);
                          #   port 0 = any free port, printed at start; "" = no VE channel
  ve_status_rate_hz: 100  # status frames per second to the VE station (<= 1000)
  ve_kp_max_n_mm: 1.0     # largest K_p (N/mm) a VE station may set
  ve_kd_max_n_s_mm: 0.02  # largest K_d (N*s/mm) a VE station may set
  ve_token_file: ""       # key file (mode 0600) the VE station proves it holds before any command; "" = key_file.
                          #   One of the two is required for the VE channel (docs/security.md, "The VE channel")
  ve_handshake_timeout_s: 1.0  # a VE connection that has not proved the key by then is closed
  send_rate_hz: 1000      # haptic samples sent per second (<= servo.rate_hz)
  handshake_timeout_s: 0.5   # hello retry interval while the peer is silent
  clock_sync_interval_s: 1.0 # clock-sync exchange period
  authenticate: true      # MAC every datagram, drop forged/replayed ones (docs/security.md); false = trusted test nets only
  send_from: servo        # servo: the servo thread sends its samples itself after its tick, non-blocking; channel:
                          #   the channel thread sends them (a hand-off and a wake-up per sample; docs/realtime.md)
  key_file: ""            # session key shared by both sites, mode 0600 (relative to this file); required when
                          #   authenticate is true: make one with `telementor keygen -o site.key`, copy it to the
                          #   other site, or pass --key-file FILE (`telementor pair` makes a fresh one per run)
  session_id: 1           # 0..4294967295, the same on both sites; datagrams of other sessions are dropped
  key_id: 1               # 0..4294967295, which key key_file holds (key rotation)

servo:
  rate_hz: 1000           # servo rate, Hz (period = 1/rate_hz)
  realtime: true          # try SCHED_FIFO (reported in one line if refused)
  priority: 80            # SCHED_FIFO priority 1..99
  cpu: -1                 # pin the servo thread to this CPU; -1 = no affinity
  lock_memory: true       # try mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)
  realtime_policy: best_effort  # best_effort: a refused SCHED_FIFO/cpu/mlockall is reported (stats "realtime")
                          #   and the servo runs on; enforce: the hrtc refuses to start (exit 1), for real sessions
  estimator: imm          # sender-side p/v/a/j estimator: imm (IMM jerk bank) | kf4 (thesis' adaptive 4-state KF) | finite-difference
  host_baseline: true     # a bare 1 kHz thread at this priority and cpu beside the servo, the yardstick of its timing
                          #   (stats servo.host_baseline_us, servo.period_us.excess_over_host; docs/realtime.md)
  host_baseline_window_s: 0.5  # it runs in alternate windows this long, so the servo is measured with and without it

device:
  type: simulated         # simulated | replay
  name: simulated-omni    # reported device name
  mass_kg: [0.2575, 0.1825, 0.22]      # effective tip mass x, y, z (Table 4.3; z = mean of x, y)
  damping_kg_s: [0.255, 0.190, 0.2225] # viscous damping x, y, z (Table 4.3; z = mean of x, y)
  force_limit_n: 3.3      # largest force norm ever sent to the device, N
  workspace_min_mm: [-80, -60, -35]    # workspace box, device frame (OMNI 160 x 120 x 70 mm)
  workspace_max_mm: [80, 60, 35]
  start_mm: [0, 0, 0]     # initial tip position
  sensor: omni            # simulated encoders: omni (Eq. 3.6 + Table 3.1 quantization) | ideal | grid
  grid_step_mm: 0.05      # quantization step for sensor: grid
  replay_csv: ""          # type replay: a t,x,y,z file (relative to this file)
  replay_loop: true       # type replay: start again at the end

hand:
  mode: scripted          # none | scripted (mentor) | passive (guided trainee) | active (trainee with its own path)
  script: letters         # letters | via_points | csv
  text: HI                # letters script: letters from CEFHILMNTVWZ and spaces
  height_mm: 40           # letter height
  lift_mm: 10             # pen lift (+z) between strokes
  speed_mm_s: 80          # mean writing speed (letters, via_points)
  centre_mm: [0, 0, 0]    # where the script is centred, device frame
  via_points_mm: []       # via_points script: [[x, y, z], ...] (>= 2), looped
  csv: ""                 # csv script: a t,x,y,z file (relative to this file)
  stiffness_n_mm: 0.5     # hand impedance: how stiffly the hand holds the stylus to its path
  damping_n_s_mm: 0.004   # hand damping
  max_force_n: 15         # the most the hand pushes
  offset_mm: [3, -2, 0]   # active mode: the trainee's path is the script shifted by this,
  scale: 1.1              #   scaled about the centre by this,
  lag_s: 0.15             #   and this late

controller:               # guiding force F = Kp (x_remote - x_local) + Kd (v_remote - v_local), Eq. 3.47
  gain_schedule:          # gains against the playout delay T_d^max (what the loop sees): linear between rows,
                          # flat beyond; lower at higher delay. Derived for the default devices and hands with
                          # predictor.bandwidth_hz 1.5 (loop gain <= 0.8, docs/telementoring.md): retune both if you change them
    - {delay_ms: 0,   kp_n_mm: 0.2,   kd_n_s_mm: 0.0032}
    - {delay_ms: 20,  kp_n_mm: 0.16,  kd_n_s_mm: 0.0026}
    - {delay_ms: 40,  kp_n_mm: 0.12,  kd_n_s_mm: 0.0019}
    - {delay_ms: 60,  kp_n_mm: 0.085, kd_n_s_mm: 0.0014}
    - {delay_ms: 80,  kp_n_mm: 0.065, kd_n_s_mm: 0.001}
    - {delay_ms: 100, kp_n_mm: 0.05,  kd_n_s_mm: 0.0008}
    - {delay_ms: 150, kp_n_mm: 0.03,  kd_n_s_mm: 0.0005}
    - {delay_ms: 200, kp_n_mm: 0.015, kd_n_s_mm: 0.00024}
  ramp_up_s: 0.5          # force envelope 0 -> 1 at start and when the link returns
  ramp_down_s: 0.2        # envelope 1 -> 0 at stop and while remote data is stale (link down: 0 at once)
  delay_filter_s: 0.25    # low-pass time constant of the delay fed to the schedule
  passivity: tdpa         # time-domain passivity on top of the schedule: tdpa (observer + damping of the energy the
                          #   channel would create, docs/telementoring.md) | off (books and observer reported only)
  damping_cap_n_s_mm: 0.02  # largest damping the passivity controller adds per axis (> 0), N*s/mm
  observer_window_s: 1.0  # the observer forgets its energy reserve with this time constant (> 0), s, ...
  observer_window_delay_ms: 45  # ... shortened as 1/T_d^max beyond this T_d^max (0: never): 0.3 s at 150 ms
  passivity_release_s: 0.02  # a force the controller scaled down returns to full no faster than 0 -> 1 in this (0..1, 0: at once), s
  oscillation_threshold_n: 0.3  # force RMS above oscillation_min_hz over 2 s in a row = a sustained oscillation, N
  oscillation_min_hz: 2.5 # the oscillation detector's high-pass corner (the hand's strokes lie below), Hz
  stall_gap_s: 0.05       # a longer gap between servo ticks is a stall: zero force, ramp up again
  peer_starving_ease_s: 0.1     # the peer says its playout of us starves (flood): force factor 1 -> gain in this time
  peer_starving_recover_s: 0.5  # ... and back to 1 in this time once it stops saying so
  peer_starving_gain: 0         # the factor's floor while the peer starves, 0..1 (docs/faults.md, floods)

predictor:                # receive-side prediction of the remote stylus (§3.6.2); switchable at run time
  method: adaptive        # none | first-order | kf4 | adaptive | auto (mixes them per axis, fitted to their measured errors)
  jerk_rate_per_s: 0      # maneuver rate of the jerk model in A(tau), 1/s (0 = the alpha*T -> 0 limit)
  speed_threshold_mm_s: 500  # adaptive switch: enter above this speed while decelerating (Eq. 3.49)
  gain: 0.75              # alpha of Eq. 3.50, in (0.5, 1)
  blend_in_s: 0.02        # blend normal -> adaptive
  blend_out_s: 0.05       # blend adaptive -> normal
  ls_window: 10           # samples in the least-squares velocity fit
  bandwidth_hz: 1.5       # band limit of the compensation inside the loop, Hz (0 = off): only motion below this
                          # is predicted; faster components pass delayed, so the loop gain stays bounded
  bandwidth_cycles: 0.25  # past a horizon of bandwidth_cycles / bandwidth_hz the band falls as this / horizon (0 = off)
  auto:                   # method auto (predictor/method_selector.hpp; tools/sweep/README.md for the figures)
    combination: min_variance  # min_variance (least-error convex mixture) | softmin (weights by own errors)
    initial: first-order  # the method used before the first score: none | first-order | kf4 | adaptive
    forgetting_s: 6       # memory of the error averages, s of sender time
    settle_s: 0.1         # predictions from the link's first states are not scored (the sender's filter settles)
    high_order_after_horizons: 0  # kf4/adaptive carry weight only after this many horizons of evidence
    unseen_motion_ratio: 3  # kf4/adaptive carry weight on an axis only while kf4's correction to first-order
                            # is within this multiple of the largest one scored there (0 = off); the hold
                            # likewise while first-order's correction to it is
    gate_trusts_skill: true  # kf4's gate allows s times more, s = first-order's RMS error / kf4's (when > 1)
    hold_gate_kf4_ratio: 3  # ... but the hold stays in while kf4's correction is this multiple of first-order's
                            # (the velocity will not last the horizon; 0 = the hold's gate always applies)
    mixture_shrink_horizons: 2  # min_variance: k / (k + n) of the weight goes to the single best method,
                                # n the evidence in horizons (a mixture needs evidence to be trusted)
    crossfade_s: 0.01     # a change of mixture fades in over this, s
    gate_skips_crossfade: true  # a candidate the unseen-motion gate shuts leaves at once, not over crossfade_s
    adaptive_ridge: 1000  # adaptive shares kf4's weight 1 : 1/this until their errors differ

jitter_buffer:            # playout of remote samples (Appendix C.4)
  mode: measured          # measured (T_d^max from the delay quantile) | preset
  preset_max_delay_ms: 100   # T_d^max in preset mode; start value in measured mode
  percentile: 0.99        # measured mode: the delay quantile
  margin_ms: 3            # added to the quantile
  hysteresis_ms: 5        # shrink T_d^max only by more than this
  window: 2000            # delays in the measurement window
  min_samples: 200        # delays needed before the first measured value
  update_interval_ms: 250 # how often T_d^max is re-evaluated
  min_max_delay_ms: 1     # clamp of T_d^max
  max_max_delay_ms: 1000
  max_missing_steps: 50   # M: ticks without data tolerated before the link is down (Case II)
  capacity: 4096          # playout slots, at least: raised to max_max_delay_ms x servo.rate_hz / 1000 + max_missing_steps + 3 if more

emulator:                 # in-process network emulation on this site's egress
  netem: ""               # tc-netem syntax, e.g. "delay 50ms 10ms loss 2%"; "" = none
  profile: ""             # or the name of configs/netem/<profile>.yaml (not both)
  seed: 1                 # emulator random seed

log:
  position_csv: ""        # per-tick CSV, host monotonic s; columns: README "Log files" ("" = none)
  every_n_ticks: 1        # log one tick in n
  stats_json: ""          # write stats here at exit ("" = none; --stats-json overrides)
