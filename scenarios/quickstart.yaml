# Quickstart: a 3 kg EO payload on a two-axis gimbal, ADIS16405 gyro, a vehicle that yaws,
# pitches and shakes a little.  `make run` runs this one.
name: quickstart
description: 3 kg payload, ADIS16405 gyro, 25 Hz rate loop, mild vehicle motion.
duration_s: 10
seed: 7
physics_hz: 2000  # the lowest rate whose metrics stay within 1 % of 16 kHz (docs/integration.md)
control_hz: 1000
gimbal:
  payload_mass_kg: 3.0
  payload_inertia_kgm2: [0.012, 0.016, 0.016]
  elevation_deg: 20
  imbalance_m: [0.001, 0.0, 0.0005]
  friction:
    azimuth: {viscous_nms_per_rad: 0.002, coulomb_nm: 0.01}
    elevation: {viscous_nms_per_rad: 0.002, coulomb_nm: 0.01}
  cable_stiffness_nm_per_rad: {azimuth: 0.02, elevation: 0.02}
motor:
  azimuth: {preset: pittman_14204s004}
  elevation: {preset: pittman_14204s004}
  amplifier: {mode: voltage, supply_v: 12}
gyro:
  preset: adis16405
  startup_calibration_s: 5
controller:
  closed_loop: {natural_hz: 25, damping: 0.7}
denoiser: {name: none}
disturbance:
  base_rate:
    sines:
      - {axis: yaw, amplitude_dps: 5.0, frequency_hz: 0.5}
      - {axis: pitch, amplitude_dps: 3.0, frequency_hz: 1.3}
      - {axis: roll, amplitude_dps: 2.0, frequency_hz: 2.1}
    random:
      - {axis: pitch, psd: [[1, 0.05], [10, 0.05], [50, 0.005]]}
metrics:
  warmup_s: 1.0
  window_s: 1.0
  exposure_s: 0.01
