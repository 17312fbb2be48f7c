# The bundled model (trailnav/models/bundled_{fp32,int8}.onnx): an ImageNet-pretrained
# EfficientNet-Lite0 + FPN trained on real urban frames (CamVid, relabelled by the shipped
# `camvid` mapping) and the simulator's garden frames with box labels, garden : real = 2 : 1 as
# in the paper; two thirds of the garden frames have the photographic look (real ground
# photographs, real panorama skies). CamVid val and a full-label garden set validate.
# Relative paths start at `trailnav train --data-root DIR`; DIR holds `camvid/` (the SegNet
# tutorial's CamVid: train/ val/ test/, each images/ + labels/) and the `sim/` sets:
#
#   trailnav generate --domain garden --n 1200 --seed 1 --out DIR/sim/garden --negative-boxes
#   trailnav generate --domain garden --look photo --n 1200 --seed 3 --out DIR/sim/photo \
#       --negative-boxes
#   trailnav generate --domain garden --n 150 --seed 1000 --out DIR/sim/garden_val
#   trailnav train --config bundled --data-root DIR --out runs/bundled
model: efficientnet_lite0_fpn
pretrained: true
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: sim/photo/images, annotations: sim/photo/annotations, weight: 1.35}
  - {kind: voc, root: sim/garden/images, annotations: sim/garden/annotations, weight: 0.65}
  - {kind: masks, root: camvid/train/images, annotations: camvid/train/labels, mapping: camvid,
     weight: 1.0, pre_scale: 0.6667}
  - {kind: masks, root: camvid/val/images, annotations: camvid/val/labels, mapping: camvid,
     use: val, pre_scale: 0.6667}
  - {kind: masks, root: sim/garden_val/images, annotations: sim/garden_val/labels,
     mapping: sim/garden_val/mapping.yaml, use: val}
augment:
  scale_range: [1.0, 1.6]
  hflip_p: 0.5
  rotate_deg: 5.0
  brightness: 0.3
  contrast: 0.5
  saturation: 0.5
  hue_deg: 12.0
  blur_p: 0.3
  noise_std: 8.0
  jpeg_p: 0.4
epochs: 4
samples_per_epoch: 1000
batch_size: 8
lr: 1.0e-3
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 0
early_stopping_metric: miou
seed: 0
num_workers: 0
device: auto
