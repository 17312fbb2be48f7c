model: erfnet_pegasus_lite
input_height_px: 240
input_width_px: 320
data:
- kind: voc
  root: data/sim/garden/images
  annotations: data/sim/garden/annotations
  split: train
  mapping: ''
  names: []
  weight: 2.0
  use: train
  val_first: 0
  skip_bad: false
  pre_scale: 1.0
- kind: cityscapes
  root: data/sim/city
  annotations: ''
  split: train
  mapping: ''
  names: []
  weight: 1.0
  use: train
  val_first: 0
  skip_bad: false
  pre_scale: 1.0
- kind: masks
  root: data/sim/garden_val/images
  annotations: data/sim/garden_val/labels
  split: train
  mapping: data/sim/garden_val/mapping.yaml
  names: []
  weight: 1.0
  use: val
  val_first: 0
  skip_bad: false
  pre_scale: 1.0
augment:
  scale_range:
  - 1.0
  - 1.5
  hflip_p: 0.5
  rotate_deg: 5.0
  brightness: 0.25
  contrast: 0.4
  saturation: 0.4
  hue_deg: 10.0
  blur_p: 0.3
  blur_sigma_px:
  - 0.5
  - 1.5
  noise_std: 8.0
  jpeg_p: 0.4
  jpeg_quality:
  - 40
  - 95
epochs: 8
batch_size: 8
samples_per_epoch: 2000
lr: 0.0005
weight_decay: 0.0001
lr_schedule: poly
early_stopping_patience: 0
early_stopping_metric: miou
seed: 0
num_workers: 0
device: auto
amp: true
tensorboard: true
progress: true
