# Baseline: rgb segmentation network, trained like the shipped GraspALL (same data, steps, batch,
# seed, flips and turns, then the batch-norm statistics recomputed):
# python -m graspall.train --config configs/models/rgb.yaml --data data/cell --val data/cell_val --out runs/rgb_12000
# python -m graspall.recalibrate --checkpoint runs/rgb_12000/model.pt --data data/cell --out checkpoints/baselines/rgb.pt
model:
  architecture: rgb
  input_size: 128
  width: 20    # 20 makes it about as large as GraspALL at inference (~0.47 M parameters)
train:
  steps: 12000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
  transpose: true       # with the flips: all 8 right-angle turns and mirrors, as GraspALL
