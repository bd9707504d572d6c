# The seed's §2 Simulink experiment (Zhang et al. 2006), in the MuJoCo loop.
#
# - The loop: PI rate loop designed for the dominant pair 20 Hz, damping 0.513 (seed eq. 2).
# - The motor is chosen so the PI zero cancels the mechanical pole (seed G_o(s) with
#   T_e = L/R = 1/(2 xi w_n) = 7.756 ms): then the closed loop is eq. 2.
# - Gyro: white noise only, variance sigma^2 = 0.0099 (deg/s)^2 held for 0.01 s, as
#   Simulink's band-limited white noise block with noise power 1e-4 and sample time 0.01
#   gives (variance = power / Ts = 0.01).  ND = sqrt(2 sigma^2 h) = 0.014071 deg/s/sqrt(Hz).
#   No gyro low-pass in the loop: the seed's w_gyro is a noise bandwidth, not a filter.
# - No base motion, no friction, no imbalance, no cable, no structural mode.
name: paper_rate_noise
description: Seed §2 rate-noise experiment, 20 Hz / 0.513 loop, held white gyro noise.
duration_s: 60
seed: 1
physics_hz: 1000  # the lowest rate whose metrics stay within 1 % of 16 kHz (docs/integration.md)
control_hz: 1000
gimbal:
  elevation_deg: 0
  imbalance_m: [0, 0, 0]
  friction:
    azimuth: {viscous_nms_per_rad: 0, coulomb_nm: 0}
    elevation: {viscous_nms_per_rad: 0, coulomb_nm: 0}
  cable_stiffness_nm_per_rad: {azimuth: 0, elevation: 0}
  gravity: false
motor:
  # R and K are free; L per axis is the value for which the designed PI zero cancels the
  # discrete mechanical pole exp(-T/T_m), T_m = J R / K^2 (controllers.pi.
  # inductance_for_cancellation; tests/test_paper_loop.py checks these numbers).  The
  # continuous-time condition T_e = 1/(2 xi w_n) = 7.756 ms becomes 7.13 ms (azimuth) and
  # 6.90 ms (elevation) with the ZOH and sampling of the 1 kHz loop.
  azimuth:
    source: "seed loop motor (R, K chosen; L for PI-zero / mechanical-pole cancellation)"
    resistance_ohm: 2.0
    inductance_h: 0.0142633942
    torque_constant_nm_per_a: 0.5
    back_emf_v_s_per_rad: 0.5
    rotor_inertia_kgm2: 0.0001
    peak_current_a: 20
  elevation:
    source: "seed loop motor (R, K chosen; L for PI-zero / mechanical-pole cancellation)"
    resistance_ohm: 2.0
    inductance_h: 0.0138048313
    torque_constant_nm_per_a: 0.5
    back_emf_v_s_per_rad: 0.5
    rotor_inertia_kgm2: 0.0001
    peak_current_a: 20
  amplifier: {mode: voltage, supply_v: 48}
gyro:
  noise:
    model: ieee
    noise_density_dps_rthz: 0.0140712
  white_hold_s: 0.01
  range_dps: 300
controller:
  closed_loop: {natural_hz: 20, damping: 0.513}
denoiser: {name: none}
metrics:
  warmup_s: 1.0
  window_s: 1.0
  exposure_s: 0.01
output:
  recording: true
