# Analog Devices ADIS16405 iSensor IMU, gyroscope channel (x, y and z alike).
source: >-
  Analog Devices ADIS16400/ADIS16405 data sheet, Rev. B, Table 1 (Specifications,
  Gyroscopes): rate noise density 0.05 deg/s/sqrt(Hz), angular random walk 2.0 deg/sqrt(h),
  in-run bias stability 0.007 deg/s (1 sigma), 3 dB bandwidth 330 Hz, dynamic range
  +-300 deg/s, sensitivity 0.05 deg/s/LSB. ND, bias stability and bandwidth were confirmed
  here only through secondary copies (the project's design notes, docs/conventions.md §2; an ADI EngineerZone thread quoting the
  data sheet); the revision letter, page and the 0.05 deg/s LSB were not confirmed (the
  0.05 deg/s LSB matches the quantisation of the SMAC-Group imudata ADIS16405 logs).
  'In-run bias stability' is the Allan minimum (ADI's usage, EngineerZone FAQ DOC-16082),
  so B = 0.007*3600/0.664 = 37.95 deg/h (an upper bound: the white noise lifts the
  minimum slightly above the flicker floor). ARW 2.0 is the derived 60*ND/sqrt(2) = 2.12
  rounded. No RRW figure: 0. Filter shape not stated: second-order Butterworth at 330 Hz.
  Output rate: the internal 819.2 SPS cannot sit on an integer divisor grid of the
  physics rate, so the output is left at the control rate.
bandwidth_hz: 330
bandwidth_damping: 0.7071
noise:
  model: ieee
  noise_density_dps_rthz: 0.05
  bias_instability_dph: 37.95
quantization_dps: 0.05
range_dps: 300
