# The stick-on-ball scene of Chapter 4, the simulated Freedom6S, the compensations, the
# simulated users and the study (`telementor hardness`), and the identification
# (`telementor identify`). Every key is optional: a missing one keeps the built-in value,
# which is the one below. Units are in the key names; durations need a unit (10ms, 20s).
# Override any key on the command line: --set users.count=20 --set study.seed=7
description: thesis values (Zhou 2010, Chapter 4 and Appendix D)

scene:
  stylus_length_mm: 130      # active end to free end (our choice; the thesis taps beyond 75 mm)
  capsule_radius_mm: 4       # the virtual stick's radius
  ball_radius_mm: 30         # the static ball (placed under each tap by the study)

device:                      # the simulated Freedom6S, at the distal-stage centre
  arm_mm: [200, 200, 200]    # levers of joints 0, 1, 2 (§4.3.2: 0.2 m for joints 1 and 2)
  mass_kg: [0.2575, 0.1825, 0.2575]        # Table 4.3 x_w, y_w; z not identified: as x
  damping_n_s_m: [0.255, 0.190, 0.255]     # Table 4.3
  coulomb_n: [0.02, 0.035, 0.02]           # Table 4.3 as printed
  spring_n_mm: [0.0072, 0.0085, 0.0072]    # Table 4.3 k_t
  gravity_g0_nm: 0.3855                    # Eq. 4.14
  rot_inertia_kg_m2: [5.0e-6, 1.1e-4, 1.1e-4]  # roll, yaw, pitch about the control point (our choice)
  rot_damping_nm_s_rad: [1.0e-5, 2.0e-4, 2.0e-4]  # wrist (our choice)
  position_quantum_mm: 0.002               # encoder quantum at the distal-stage centre (our choice)
  angle_quantum_rad: 1.0e-4
  force_limit_n: 2.5                       # the seam's clamp
  torque_limit_nm: 0.25
  linear_stiffness_n_mm: 1.0               # §4.2.3: about 1000 N/m at the distal-stage centre
  angular_stiffness_nm_rad: {pitch: 4.0, roll: 0.2, yaw: 2.5}   # §4.2.3

compensation:
  mass_kg: [0.2575, 0.1825, 0.2575]        # m of Eq. 4.22 (identified: Table 4.3)
  damping_n_s_m: [0.255, 0.190, 0.255]     # b of Eq. 4.22
  gravity_nm: 0.35                         # Joint 0, lowered from 0.3855 (§4.4.1)
  ratio_low: 2.0                           # K_max/K_min of Eq. 4.24 at 0.1-0.3 N/mm
  ratio_high: 2.25                         # and at 0.4-0.6 N/mm
  ratio_switch_n_mm: 0.35
  filter:                                  # the Chapter 3 4-state filter on the encoder position
    resolution_mm: 0.001                   # ±Δ of the 0.002 mm quantum
    sigma_min_mm_s3: 2.0e4
    sigma_max_mm_s3: 3.0e5
    sigma_step_mm_s3: 1.0e3

users:                        # the simulated population (uniform per user unless said)
  count: 10                   # as the thesis' 10 subjects
  stiffness_n_mm: [0.2, 0.8]  # pinch grasp (order of Hajian & Howe 1997)
  damping_n_s_m: [2.0, 4.0]
  rot_stiffness_nm_rad: [0.1, 0.6]      # about the holding point (order of Kuchenbecker et al. 2003)
  rot_damping_nm_s_rad: [0.003, 0.010]
  holding_mm: [50, 80]        # holding point along the stylus
  velocity_m_s: [0.1, 0.45]   # 95 % of incoming velocities (§4.5.2), log-normal
  acceleration_m_s2: [0.5, 5.4]   # 95 % of incoming accelerations, log-normal
  case1_offset_mm: [15, 40]   # Case I collision point beyond the holding point
  case2_margin_mm: 12         # Case II collision point this far from either end of [0, holding]
  taps_per_case: 3
  jnd_force: 0.10             # Weber fraction of force (Jones 1989; Pang et al. 1991)
  jnd_torque: 0.127           # of torque in a pinch grasp (the thesis' [111])
  jnd_spread: 0.25            # per-user log-normal spread of the JNDs
  slight_jnd: 1.0             # |z| below: C; up to clear_jnd: B/D; beyond: A/E
  clear_jnd: 2.0

study:
  stiffness_n_mm: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
  methods: [none, direct, fixed-origin, variable-stiffness]
  servo_rate_hz: 1000
  window: 10ms                # rate-hardness window after the first contact tick
  holding_quantum_mm: 1       # the membrane potentiometer's resolution
  seed: 1

identify:
  joint1: {inertia_kg_m2: 0.0103, damping_nm_s_rad: 0.0102, stiffness_nm_rad: 0.3395, coulomb_nm: 0.0008}  # Table 4.2
  joint2: {inertia_kg_m2: 0.0073, damping_nm_s_rad: 0.0076, stiffness_nm_rad: 0.2847, coulomb_nm: 0.0014}
  excitation: 20s             # per excitation, as in the thesis
  settle: 10s                 # the transient left out of each fit
  sample_rate_hz: 1000
  encoder_quantum_rad: 1.0e-5
  torque_noise_nm: 5.0e-4
  arm_mm: 200                 # Table 4.2 -> Table 4.3
  gravity: {g0_nm: 0.3855, inertia_kg_m2: 0.012, coulomb_nm: 0.002, range_rad: 1.0, step_rad: 0.0872664626}
  seed: 1
