# The second stage of the bundled model: the first stage (`--config bundled`, runs/bundled)
# refined for 2 epochs at a lower learning rate, with the simulator's garden frames also drawn
# with their exact full labels (`sim/garden_full`) beside the box-labelled ones, and the
# labelled perspective views of real panoramas (`sim/views`). Garden : real = 2.3 : 1.15.
# Relative paths of the data start at `trailnav train --data-root DIR`; `init` at the folder
# the command runs in. Data, beside the first stage's:
#
#   trailnav generate --domain garden --n 600 --seed 77 --out DIR/sim/garden_full
#   trailnav generate --domain views --n 300 --seed 5 --out DIR/sim/views
#   trailnav train --config bundled_refine --data-root DIR --out runs/bundled_refine
model: efficientnet_lite0_fpn
init: runs/bundled/best.pt
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: sim/photo/images, annotations: sim/photo/annotations, weight: 1.1}
  - {kind: voc, root: sim/garden/images, annotations: sim/garden/annotations, weight: 0.5}
  - {kind: masks, root: sim/garden_full/images, annotations: sim/garden_full/labels,
     mapping: sim/garden_full/mapping.yaml, weight: 0.7}
  - {kind: masks, root: sim/views/images, annotations: sim/views/labels,
     mapping: sim/views/mapping.yaml, weight: 0.2}
  - {kind: masks, root: camvid/train/images, annotations: camvid/train/labels, mapping: camvid,
     weight: 0.95, pre_scale: 0.6667}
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
epochs: 2
samples_per_epoch: 1000
batch_size: 8
lr: 3.0e-4
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 0
early_stopping_metric: miou
seed: 2
num_workers: 0
device: auto
