# Ablation: GraspALL with the histogram-mean luminance index in place of the PLC; everything else as configs/graspall.yaml,
# trained at 1500 steps (a quarter of the 6000 shipped when the table was made), as the reference run of the full model:
#   python -m graspall.train --config configs/graspall.yaml --steps 1500 --data data/cell --val data/cell_val --out runs/ablation_full
# python -m graspall.train --config configs/models/ablation_histogram_mean.yaml --data data/cell --val data/cell_val --out runs/ablation_histogram_mean
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  plc: histogram-mean
train:
  steps: 1500           # a quarter of the 6000 shipped when the table was made (a stated, reduced budget)
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
  transpose: true
