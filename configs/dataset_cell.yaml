# The dataset of the trial cell: every scene is built in the cell of configs/sim_trials.yaml (rail,
# arm at its home pose, tubs, garments laid in its drop patch) and seen by its camera, so the shipped
# model learns from what the loop acts on. The trial config's `world` section is the base; the keys
# below override it. Three folders from three seeds: train (seed 0), validation (seed 1, every choice
# of variant and schedule), test (seed 2, the reported figures only):
#   python -m sim.generate --config configs/dataset_cell.yaml --out data/cell
#   python -m sim.generate --config configs/dataset_cell.yaml --out data/cell_val --seed 1 --scenes 100
#   python -m sim.generate --config configs/dataset_cell.yaml --out data/cell_test --seed 2 --scenes 200
dataset:
  cell: configs/sim_trials.yaml
  scenes: 1900           # the paper's MIGG scale: about 1,900 groups, 15,200 images
  test_fraction: 0.0     # the folder is one split; validation and test are their own seeds
  seed: 0
scene:
  garments_min: 1
  garments_max: 3        # the trials lay 1-2; a third teaches garments touching and overlapping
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
