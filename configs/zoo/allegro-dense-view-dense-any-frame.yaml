# The Allegro's camera-view model on views drawn like a real camera's (issue 27): the shipped
# any-frame model (allegro-dense-view-long-any-frame) fine-tuned on configs/view-dense.yaml's
# views (dense draws, the hand's visibility cast against its meshes, farthest-point samples of
# what is seen) for 20,000 steps
# at lr 5e-4, a fresh cosine. Judged as any any-frame recipe (its own sensor's views, complete
# clouds, and ray-cast views); shipped as grippers/allegro/pretrained/dense-any-frame.ckpt if better.
configs: [configs/default.yaml, configs/any-frame.yaml, configs/view.yaml, configs/view-dense.yaml]
gripper: allegro
cloud: dense
frame: any
seed: 3
max_steps: 10221  # cut short on 2026-12-23 from 20,000 at the step it had reached, and judged:
# its hand mask had learned the table, not the object (docs/inference.md, section 7), so its
# successor allegro-dense-view-objects-any-frame trains on the same views with table-less scenes
priority: 3
