# A camera's view drawn densely (issue 27), on top of configs/view.yaml: the hand, the object and
# the table drawn 4 times as densely for the view test (2,048 hand points), 3 mm pixels at 0.5 m,
# and the 512 points the model reads are farthest-point samples of what the camera sees, as the
# predictor resamples a real camera's cloud (--data.sensor.oversample, gripper_cvae/data/sensor.py).
# Measured against ray-cast views (python benchmarks/sensor_vs_raycast.py, docs/inference.md section
# 7): a third of configs/view.yaml's visible points were hidden surface that leaked through its
# depth test (512 samples, 4 mm pixels), and its object's points were random where the hand's were
# evenly spread, so the hand mask learned a spacing that a real camera's cloud does not have.
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml --config configs/view.yaml --config configs/view-dense.yaml
model:
  init_from: grippers/allegro/pretrained/dense-any-frame.ckpt   # the shipped camera-view model
  lr: 5.0e-4
data:
  sensor:
    oversample: 4
    pixel_mm: 3.0
