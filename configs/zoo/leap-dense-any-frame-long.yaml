# The LEAP's any-frame model, trained on (issue 28: any-frame LEAP): the first run
# (leap-dense-any-frame, 60,000 steps) had its best validation at step 57,000, still falling near
# its end, and reads 21.9 degrees mean rotation on complete clouds against the Allegro's 1.8. This
# run starts from those weights (the LEAP any-frame model shipped at commit 2ed0873) for 60,000
# steps more at half the learning rate, a fresh cosine, on the same clouds. Judged as any
# any-frame recipe; shipped as grippers/leap/pretrained/dense-any-frame.ckpt if better.
configs: [configs/default.yaml, configs/any-frame.yaml]
gripper: leap
cloud: dense
frame: any
seed: 1
max_steps: 60000
priority: 5
options:
  model.init_from: grippers/leap/pretrained/dense-any-frame.ckpt
  model.lr: 1.0e-3
