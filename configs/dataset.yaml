# Default multi-illumination dataset: a few hundred sofa and bed scenes at 256 x 256,
# each rendered under 8 light settings (one group). Every key is optional; the values
# here are the code defaults written out so a reader can see and change them.
dataset:
  scenes: 300
  test_fraction: 0.15
  seed: 0
scene:
  types: [sofa, bed]
  categories: [top, trousers, brief, skirt, sock, glove, hat, tie, scarf]
  garments_min: 1
  garments_max: 4
camera:
  size: 256
  fov_deg: 60.0
  height_m: 2.0
lighting:
  levels: 8
sensor:
  max_gain: 8.0
depth_noise:
  enabled: false
