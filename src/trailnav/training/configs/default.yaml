# trailnav's default: the paper's data recipe with the ERFNet reference optimiser (lr 5e-4, poly
# decay, weight decay 1e-4), 320x240 for the robot loop, and sim-to-real photometric jitter.
model: erfnet_pegasus
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: data/garden/images, annotations: data/garden/annotations, weight: 2.0,
     use: split, val_first: 100}
  - {kind: cityscapes, root: data/cityscapes, split: train, weight: 1.0,
     pre_scale: 0.25}
  - {kind: cityscapes, root: data/cityscapes, split: val, use: val, pre_scale: 0.25}
augment:
  scale_range: [0.5, 1.25]
  hflip_p: 0.5
  rotate_deg: 5.0
  brightness: 0.2
  contrast: 0.3
  saturation: 0.3
  hue_deg: 8.0
  blur_p: 0.3
  noise_std: 6.0
  jpeg_p: 0.3
epochs: 150
batch_size: 8
lr: 5.0e-4
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 20
early_stopping_metric: miou
