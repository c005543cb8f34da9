# Scenes as scene preparation leaves them, beside the views of configs/view.yaml and
# configs/view-dense.yaml: of the clouds that hold a grasped object, half hold it with its table
# and half without (the table cut away, as ScenePreparation's plane step cuts it), so that the hand
# mask learns to tell the object's points from the hand's and not only the table's
# (docs/inference.md, section 7).
data:
  sensor:
    table_chance: 0.5
