# The Allegro camera-view model's hand mask alone, fine-tuned on scenes as scene preparation leaves
# them (issue 27): the shipped any-frame model's mask rejects a fifth of a grasped object's points
# (docs/inference.md, section 7), and with the object's points removed 78.5% of ray-cast scenes
# converge against 59.0%. The objects recipe fine-tuned the whole model on these scenes and read
# worse on everything (retired 2026-12-23); here every other component is frozen
# (--model.trainable, gripper_cvae/model/cvae.py), so only the mask can change what the model
# reads. configs/view-dense.yaml's views (mesh occlusion, farthest-point thinning) with
# configs/view-objects.yaml's scenes (half the objects without their table), 10,000 steps at
# lr 1e-3, a fresh cosine. Judged as any any-frame recipe (its own sensor's views, complete
# clouds, ray-cast views of the hand and ray-cast scenes); shipped as
# grippers/allegro/pretrained/dense-any-frame.ckpt if better.
configs: [configs/default.yaml, configs/any-frame.yaml, configs/view.yaml, configs/view-dense.yaml, configs/view-objects.yaml]
gripper: allegro
cloud: dense
frame: any
seed: 5
max_steps: 10000
priority: 9
options:
  model.trainable: [hand_mask]
  model.lr: 1.0e-3
