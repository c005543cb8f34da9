# The Allegro's camera-view model (issue 27), trained on: the first view run
# (allegro-dense-view-any-frame, 30,000 steps) was still improving at its last step (its best
# validation there), 47.6 degrees mean rotation on its sensor's views against the shipped
# any-frame model's 62.3. This run starts from those weights for 30,000 steps more at half its
# learning rate, on the same clouds (configs/view.yaml). Judged as any any-frame recipe.
configs: [configs/default.yaml, configs/any-frame.yaml, configs/view.yaml]
gripper: allegro
cloud: dense
frame: any
seed: 1
max_steps: 30000
priority: 3
options:
  model.init_from: training/allegro-dense-view-any-frame/best-epoch=29-step=30000.ckpt
  model.lr: 5.0e-4
