# The seed's question in closed loop: which denoiser gives the lower LOS error, and by how much?
# The seed's gyro (AR(2) intrinsic noise above a white floor, seed §3) on the seed's
# 20 Hz / 0.513 rate loop (seed §2, the paper_rate_noise plant and motors), with a
# realistic vehicle base motion.  Run:
#   losim compare scenarios/compare_paper.yaml --denoisers none,lowpass,kalman-ar2,kalman-colored,wavelet-causal --seeds 16
name: compare_paper
description: Seed gyro on the seed's 20 Hz loop, vehicle base motion; compare denoisers in the loop.
duration_s: 20
seed: 100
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
  azimuth:
    source: "seed loop motor, as paper_rate_noise.yaml"
    resistance_ohm: 2.0
    inductance_h: 0.0142633942
    torque_constant_nm_per_a: 0.5
    back_emf_v_s_per_rad: 0.5
    rotor_inertia_kgm2: 0.0001
    peak_current_a: 20
  elevation:
    source: "seed loop motor, as paper_rate_noise.yaml"
    resistance_ohm: 2.0
    inductance_h: 0.0138048313
    torque_constant_nm_per_a: 0.5
    back_emf_v_s_per_rad: 0.5
    rotor_inertia_kgm2: 0.0001
    peak_current_a: 20
  amplifier: {mode: voltage, supply_v: 48}
gyro:
  preset: seed_gyro_1khz
controller:
  closed_loop: {natural_hz: 20, damping: 0.513}
denoiser: {name: none}
disturbance:
  base_rate:
    sines:
      - {axis: yaw, amplitude_dps: 3.0, frequency_hz: 0.3}
      - {axis: pitch, amplitude_dps: 2.0, frequency_hz: 1.1}
    random:
      - {axis: roll, psd: [[0.5, 0.02], [5, 0.02], [50, 0.0002]]}
      - {axis: pitch, psd: [[0.5, 0.03], [5, 0.03], [50, 0.0003]]}
      - {axis: yaw, psd: [[0.5, 0.01], [5, 0.01], [50, 0.0001]]}
metrics:
  warmup_s: 2.0
  window_s: 1.0
  exposure_s: 0.01
