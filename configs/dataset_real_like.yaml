# The "real-like" target domain in the trial cell: the cell of configs/sim_trials_real_like.yaml
# (the same rail, arm, tubs and pick area as the training cell) seen by another camera in another
# room, for measuring sim-to-real adaptation (python -m adapters.train) without real captures.
# Its `world` section (the camera, light, fabrics and sensor that differ from the training sim)
# is this config's base. Three folders from three seeds, none used by the training data (0, 1, 2):
#   python -m sim.generate --config configs/dataset_real_like.yaml --out data/real_like
#   python -m sim.generate --config configs/dataset_real_like.yaml --out data/real_like_val --seed 8 --scenes 60
#   python -m sim.generate --config configs/dataset_real_like.yaml --out data/real_like_test --seed 9 --scenes 200
# data/real_like is the adaptation target (unlabelled: its labels are never read); data/real_like_val
# makes every choice of band and weights; data/real_like_test gives the reported figures only.
dataset:
  cell: configs/sim_trials_real_like.yaml
  scenes: 300
  test_fraction: 0.0     # each folder is one split; validation and test are their own seeds
  seed: 7
scene:
  garments_min: 1
  garments_max: 3        # as the training cell's dataset (configs/dataset_cell.yaml)
  fold_probability: 0.75
  # The shipped checkpoints were trained on folders made before stacked garments fell at finer steps
  # and before crossing cloth was laid again; these two lines keep this command making those folders.
  # Drop them for data with the trial cell's settling (configs/sim_trials.yaml).
  stacked_fall_substeps: 1
  reject_crossing_cloth: false
  # ... and they were meshed at each category's own edge length, which the trial cell coarsens for
  # speed: this keeps it (drop it for data meshed as the trials mesh).
  mesh_spacing_scale: {top: 1.0, trousers: 1.0, brief: 1.0, skirt: 1.0, sock: 1.0, glove: 1.0, hat: 1.0, scarf: 1.0}
lighting:
  levels: 8
