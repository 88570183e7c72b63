# GraspALL at the frames' own scale: the network takes the cell's 256 x 256 frames unscaled (a sock,
# a glove or a brief covers about 27 x 27 pixels' worth of area, against 13 x 13 at 128) and trains
# on random 128 x 128 windows of them, so a training step costs what a whole frame at 128 does;
# inference runs on the whole frame.
#   python -m graspall.train --config configs/models/graspall_patch.yaml --data data/cell --val data/cell_val --out runs/cell1900_graspall_patch
#   python -m graspall.recalibrate --checkpoint runs/cell1900_graspall_patch/model.pt --data data/cell --out CKPT
# Otherwise configs/graspall.yaml's recipe (the same model, depth_skips on, steps, seed and augmentation).
model:
  architecture: graspall
  input_size: 256        # frames are 256 x 256: the network sees them unscaled
  width: 16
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
  steps: 6000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 500
  log_every: 25
  patch: 128           # trained on random 128 x 128 windows at the frames' own scale
  transpose: true       # with the flips: all 8 right-angle turns and mirrors (sofa and bed frames differ by 90 deg)
