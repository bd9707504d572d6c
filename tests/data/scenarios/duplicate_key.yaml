# A key given twice: YAML would keep the last one silently; losim refuses it.
name: duplicate
duration_s: 2.5
gyro:
  preset: adis16405
  latency_s: 0.0
  preset: mpu6050
