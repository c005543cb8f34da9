# Sensor-like clouds (training, validation, test): the points one random camera sees, with
# 1 mm Gaussian noise. Combine: --config configs/default.yaml --config configs/sensor.yaml
# (measured in docs/inference.md). Every field: gripper_cvae/sensor.py.
data:
  sensor:
    view: true
    noise_mm: 1.0
