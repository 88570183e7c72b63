# The end-to-end illumination benchmark (python -m bench.illumination): every method through
# run_sim.py's trials at luminance 0-40 / 40-80 / 80-120, 15 attempts per bin and round,
# 3 rounds, on seed 20000 (never used while developing; the training data is seed 0). Every model is
# trained on data/cell by the same recipe at 12000 steps (README, "Reproducing the shipped checkpoints").
# The first method is the one the report's findings speak for.
trials_config: configs/sim_trials.yaml
seed: 20000
trials: 15
rounds: 3
methods:
  - {name: graspall, checkpoint: checkpoints/graspall.pt, strategy: depth-optimal}
  - {name: rgb, checkpoint: checkpoints/baselines/rgb.pt, strategy: depth-optimal}
  - {name: early-fusion, checkpoint: checkpoints/baselines/early_fusion.pt, strategy: depth-optimal}
  - {name: two-stream, checkpoint: checkpoints/baselines/two_stream.pt, strategy: depth-optimal}
  - {name: graspall-centre, checkpoint: checkpoints/graspall.pt, strategy: centre}
# Segmentation is scored on the cell's test set: its own seed (2), 200 scenes, generated if missing by
# python -m sim.generate --config configs/dataset_cell.yaml --out data/cell_test --seed 2 --scenes 200
dataset_config: configs/dataset_cell.yaml
data: data/cell_test
split: all
test_seed: 2
test_scenes: 200
speed_runs: 100
threads: 2
figure_luminance: [8, 25, 60, 105]
