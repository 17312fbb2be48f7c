# The simulator-only ERFNet recipe (the paper's CG recipe on simulator data; the recipe of
# `trailnav experiment paper`). Garden frames with box labels (path boxes inside the trail + a few grass and
# sky boxes) and city frames with full Cityscapes labels, weighted 2:1; a held-out garden set
# (another seed) with full labels validates. 320x240 for the robot loop. Data and commands:
# trailnav/models/MODEL_CARD.md. Relative paths start at `trailnav train --data-root`.
#
#   trailnav generate --domain garden --n 2000 --seed 1 --out sim/garden --negative-boxes
#   trailnav generate --domain city --n 1000 --seed 2 --out sim/city
#   trailnav generate --domain garden --n 150 --seed 1000 --out sim/garden_val
#   trailnav train --config sim --data-root . --out runs/sim
model: erfnet_pegasus_lite
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: sim/garden/images, annotations: sim/garden/annotations,
     weight: 2.0}
  - {kind: cityscapes, root: sim/city, split: train, weight: 1.0}
  - {kind: masks, root: sim/garden_val/images, annotations: sim/garden_val/labels,
     mapping: sim/garden_val/mapping.yaml, use: val}
augment:
  scale_range: [1.0, 1.5]   # frames are rendered at the model size: zoom in, never pad
  hflip_p: 0.5
  rotate_deg: 5.0
  brightness: 0.25
  contrast: 0.4
  saturation: 0.4
  hue_deg: 10.0
  blur_p: 0.3
  noise_std: 8.0
  jpeg_p: 0.4
epochs: 8
samples_per_epoch: 2000
batch_size: 8
lr: 5.0e-4
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 0
early_stopping_metric: miou
seed: 0
num_workers: 0
device: auto
