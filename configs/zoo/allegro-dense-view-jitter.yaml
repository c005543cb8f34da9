# The Allegro's view reader read at an estimated root frame (issue 27): the predictor hands the view
# reader a camera's view moved into the root frame of the best pose hypotheses, before refinement,
# and those are a few degrees and millimetres off (docs/inference.md, section 7). The shipped reader
# learned from views given back in the true root frame; this recipe fine-tunes it on the same views
# given back in a root frame off by up to 10 degrees and 10 mm (--data.sensor.root_error_deg,
# root_error_mm, gripper_cvae/data/sensor.py), 4,000 steps at lr 2.5e-4 on a fresh cosine. Judged
# as the reader was (the joints of refined ray-cast and pinhole-sensor views, benchmarks/zoo.py);
# shipped as grippers/allegro/pretrained/dense-view.ckpt if better on both.
configs: [configs/default.yaml, configs/long.yaml, configs/view-reader.yaml]
gripper: allegro
cloud: dense
frame: view
seed: 4
max_steps: 4000
priority: 11
options:
  model.init_from: grippers/allegro/pretrained/dense-view.ckpt
  model.lr: 2.5e-4
  data.sensor.root_error_deg: 10.0
  data.sensor.root_error_mm: 10.0
