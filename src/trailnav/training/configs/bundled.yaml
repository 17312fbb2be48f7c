# The first stage of the bundled model (trailnav/models/bundled_{fp32,int8}.onnx; the second is
# bundled_stage2.yaml): an ImageNet-pretrained
# EfficientNet-Lite0 + FPN trained on real urban frames (CamVid, relabelled by the
# shipped `camvid` mapping), the labelled perspective views of real panoramas (trails, and
# meadows with no path), and the simulator's frames with exact labels: the photographic garden,
# meadow and forest trails (worn dirt, two-track, dry grass beside them, from off the trail,
# forks) and ground with no trail at all, and the procedural garden. Every photographic frame
# and view uses the `train` asset split only, so the `heldout` look is one the model never saw.
# Greyscale frames and colour casts in the augmentation keep the model from telling a trail by
# its colour alone. CamVid val and a full-label garden set validate.
# Relative paths start at `trailnav train --data-root DIR`; DIR holds `camvid/` (the SegNet
# tutorial's CamVid: train/ val/ test/, each images/ + labels/) and the `sim/` sets:
#
#   trailnav generate --domain garden --look photo --assets train --n 1000 --seed 3 \
#       --negative-fraction 0.1 --out DIR/sim/photo_train
#   trailnav generate --domain garden --look photo --assets train --n 800 --seed 31 \
#       --meadow-fraction 1 --negative-fraction 0.25 --off-trail-fraction 0.3 --out DIR/sim/meadow
#   trailnav generate --domain garden --look photo --assets train --n 400 --seed 41 \
#       --meadow-fraction 1 --negative-fraction 0.3 --off-trail-fraction 0.3 --out DIR/sim/meadow2
#   trailnav generate --domain garden --n 500 --seed 77 --out DIR/sim/garden_full
#   trailnav generate --domain views --assets train --n 500 --seed 5 --out DIR/sim/views_train
#   trailnav generate --domain garden --n 150 --seed 1000 --out DIR/sim/garden_val
#   trailnav train --config bundled --data-root DIR --out runs/bundled
model: efficientnet_lite0_fpn
pretrained: true
input_height_px: 240
input_width_px: 320
data:
  - {kind: masks, root: sim/photo_train/images, annotations: sim/photo_train/labels,
     mapping: sim/photo_train/mapping.yaml, weight: 1.0}
  - {kind: masks, root: sim/meadow/images, annotations: sim/meadow/labels,
     mapping: sim/meadow/mapping.yaml, weight: 1.0}
  - {kind: masks, root: sim/meadow2/images, annotations: sim/meadow2/labels,
     mapping: sim/meadow2/mapping.yaml, weight: 0.5}
  - {kind: masks, root: sim/garden_full/images, annotations: sim/garden_full/labels,
     mapping: sim/garden_full/mapping.yaml, weight: 0.5}
  - {kind: masks, root: sim/views_train/images, annotations: sim/views_train/labels,
     mapping: sim/views_train/mapping.yaml, weight: 0.35}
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
  grayscale_p: 0.25
  channel_gain: 0.15
  blur_p: 0.3
  noise_std: 8.0
  jpeg_p: 0.4
epochs: 5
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
