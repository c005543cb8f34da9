# The Allegro's camera-view model (issue 27): the shipped any-frame model fine-tuned on pinhole
# views, half of them with a grasped object and a table (configs/view.yaml). Shipped as
# grippers/allegro/pretrained/dense-any-frame.ckpt when it beats the shipped one on both of the
# zoo's any-frame figures (its sensor's clouds and complete ones).
configs: [configs/default.yaml, configs/any-frame.yaml, configs/view.yaml]
gripper: allegro
cloud: dense
frame: any
seed: 0
max_steps: 30000
priority: 3
