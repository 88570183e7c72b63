# Candidate (not shipped): the shipped GraspALL at width 24 (the shipped 16), trained by the shipped recipe
# at the ablations' 1500 steps (a quarter of the 6000 shipped then), to measure whether the network's width limits it
# (the 6000-step model fitted its own training scenes to only 56 mIoU):
# python -m graspall.train --config configs/models/graspall_width24.yaml --data data/cell --val data/cell_val --out runs/width24
# Beside it, the shipped width at the same steps: runs/ablation_full (configs/graspall.yaml --steps 1500).
model:
  architecture: graspall
  input_size: 128        # frames are resized to this for the network; masks come back at frame size
  width: 24
  plc: learned           # learned | none (ablation Model-1) | histogram-mean
  curves: 12             # N
  curve_points: 256      # R
  temperature: 0.02
  curve_init: ladder
  ema_alpha: 0.05
  library_size: 8
  use_lrl: true
  use_srl: true
  structure_source: library+live
  depth_skips: true      # ours: the depth encoder's H/2..H/8 stages feed the decoder's skips (+8.3 mIoU)
  w_ce: 1.0
  w_align: 1.0
  w_sc: 0.1
  w_bce: 0.5
  w_retinex: 0.5
train:
  steps: 1500
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
  transpose: true       # with the flips: all 8 right-angle turns and mirrors (sofa and bed frames differ by 90 deg)
