# A gimbal on a ground vehicle: broadband angular vibration on all three axes, vertical
# linear vibration, a structural mode in the elevation drive, Coulomb friction, cable,
# imbalance, and an ADXRS453 gyro with its 77.5 Hz bandwidth.
#
# The angular-rate PSDs are a tracked/wheeled-vehicle-like shape (flat from 1 to 10 Hz,
# falling above; a few deg/s RMS); the vertical vibration 0.005 g^2/Hz from 5 to 200 Hz
# (about 1 g RMS).  They are representative, not a standard's table.
name: vehicle_vibration
description: Ground-vehicle vibration, ADXRS453 gyro, elevation structural mode at 140 Hz.
duration_s: 20
seed: 11
physics_hz: 8000  # the lowest rate whose metrics stay within 1 % of 16 kHz (docs/integration.md)
control_hz: 1000
gimbal:
  payload_mass_kg: 4.0
  payload_inertia_kgm2: [0.016, 0.022, 0.022]
  elevation_deg: 10
  imbalance_m: [0.002, 0.0, 0.001]
  friction:
    azimuth: {viscous_nms_per_rad: 0.003, coulomb_nm: 0.02}
    elevation: {viscous_nms_per_rad: 0.003, coulomb_nm: 0.02}
  cable_stiffness_nm_per_rad: {azimuth: 0.05, elevation: 0.05}
  structural_mode: {axis: elevation, frequency_hz: 140, damping: 0.03}
motor:
  azimuth: {preset: pittman_14204s004}
  elevation: {preset: pittman_14204s004}
  amplifier: {mode: voltage, supply_v: 12}
gyro:
  preset: adxrs453
  startup_calibration_s: 5
controller:
  closed_loop: {natural_hz: 20, damping: 0.7}
denoiser: {name: none}
disturbance:
  base_rate:
    random:
      - {axis: roll, psd: [[1, 0.5], [10, 0.5], [100, 0.005]]}
      - {axis: pitch, psd: [[1, 0.8], [10, 0.8], [100, 0.008]]}
      - {axis: yaw, psd: [[1, 0.3], [10, 0.3], [100, 0.003]]}
  linear_vibration:
    random:
      - {axis: z, psd: [[5, 0.005], [200, 0.005]]}
metrics:
  warmup_s: 2.0
  window_s: 1.0
  exposure_s: 0.01
