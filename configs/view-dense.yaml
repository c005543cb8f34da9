# A camera's view as a real camera gives it (issue 27), on top of configs/view.yaml: the hand, the
# object and the table drawn 4 times as densely for the view test (2,048 hand points), the hand's
# points that the depth test (3 mm pixels at 0.5 m) sees cast against the hand's own meshes (no
# hidden surface let through), and the 512 points the model reads farthest-point samples of what
# the camera sees, as the predictor resamples a real camera's cloud (--data.sensor.oversample,
# --data.sensor.occlusion; gripper_cvae/data/sensor.py). Measured against views ray-cast from the
# meshes (docs/inference.md, section 7): configs/view.yaml's depth test (512 samples, 4 mm pixels)
# lets a third of its visible points come from hidden surface, and gives ~190 distinct points where
# a camera's cloud gives the model 512.
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml --config configs/view.yaml --config configs/view-dense.yaml
model:
  init_from: grippers/allegro/pretrained/dense-any-frame.ckpt   # the shipped camera-view model
  lr: 5.0e-4
data:
  sensor:
    oversample: 4
    pixel_mm: 3.0
    occlusion: mesh
