# A view reader (issue 27): a root-frame model fine-tuned on camera views given back in the root
# frame, the joints a camera's cloud answers once an any-frame model has estimated its pose and moved
# it there (Predictor(joint_model=...), viewpoint origin). The project's pinhole camera 0.3-0.7 m
# from the hand (its direction uniform over the sphere), range noise of 1 mm at 0.5 m growing with
# the square of the depth along each ray; the hand drawn 4 times as densely for the view test, the
# points the depth test (3 mm pixels at 0.5 m) sees cast against the hand's own meshes, the 512
# points read farthest-point samples of what the camera sees (configs/view-dense.yaml's views);
# in one cloud of four the complete clean cloud, so that the reader still reads a whole hand.
# Start it from the gripper's shipped dense model: --model.init_from grippers/<gripper>/pretrained/dense.ckpt
# gripper-cvae fit --config configs/default.yaml --config configs/long.yaml --config configs/view-reader.yaml
model:
  lr: 5.0e-4                   # a quarter of the default's: the weights start trained
data:
  sensor:
    camera: true
    root_frame: true
    view: true
    pinhole: true
    range_noise_mm: 1.0
    oversample: 4
    pixel_mm: 3.0
    occlusion: mesh
    share: 0.75
