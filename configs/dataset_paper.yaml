# Paper-scale dataset: 512 x 512 images as in MIGG (15,384 image triplets = 1,923 scenes x 8).
dataset:
  scenes: 1923
  test_fraction: 0.155
  seed: 0
camera:
  size: 512
lighting:
  levels: 8
