# Ablation: GraspALL with one fixed slot in place of the PLC (the paper's Model-1); everything else as configs/graspall.yaml,
# trained at 1500 steps (a quarter of the 6000 shipped when the table was made), as the reference run of the full model:
#   python -m graspall.train --config configs/graspall.yaml --steps 1500 --data data/cell --val data/cell_val --out runs/ablation_full
# python -m graspall.train --config configs/models/ablation_no_plc.yaml --data data/cell --val data/cell_val --out runs/ablation_no_plc
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  plc: none
train:
  steps: 1500           # a quarter of the 6000 shipped when the table was made (a stated, reduced budget)
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
  transpose: true
