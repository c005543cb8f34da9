# The Allegro's camera-view model on scenes whose table is sometimes gone (issue 27): the shipped
# any-frame model fine-tuned on configs/view-dense.yaml's views with configs/view-objects.yaml's
# scenes (half the objects without their table) for 12,000 steps at lr 5e-4, a fresh cosine.
# Judged as any any-frame recipe (its own sensor's views, complete clouds, ray-cast views of the
# hand and ray-cast scenes); shipped as grippers/allegro/pretrained/dense-any-frame.ckpt if better.
configs: [configs/default.yaml, configs/any-frame.yaml, configs/view.yaml, configs/view-dense.yaml, configs/view-objects.yaml]
gripper: allegro
cloud: dense
frame: any
seed: 4
max_steps: 12000
priority: 4
