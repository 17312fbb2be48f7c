# The second stage of the bundled model: the first stage (`trailnav train --config bundled`,
# runs/bundled/best.pt) fine-tuned briefly at a lower learning rate on 300 fresh frames of the
# photographic simulator (half of the trail scenes meadow and forest trails, 30 % ground with
# no trail, a fifth of the trail frames from beside the trail, `train` assets) and CamVid
# train, with the site preset's augmentation (zoomed out as well as in). Relative paths start
# at `trailnav train --data-root DIR`:
#
#   trailnav generate --domain garden --look photo --assets train --n 300 --seed 0 \
#       --frames-per-scene 20 --meadow-fraction 0.5 --negative-fraction 0.3 \
#       --off-trail-fraction 0.2 --out DIR/sim/stage2
#   trailnav train --config bundled_stage2 --data-root DIR --out runs/bundled_stage2
#
# (run from the folder that holds runs/bundled, the first stage's output).
model: efficientnet_lite0_fpn
init: runs/bundled/best.pt
input_height_px: 240
input_width_px: 320
data:
  - {kind: masks, root: sim/stage2/images, annotations: sim/stage2/labels,
     mapping: sim/stage2/mapping.yaml, weight: 1.0}
  - {kind: masks, root: camvid/train/images, annotations: camvid/train/labels, mapping: camvid,
     weight: 0.5, pre_scale: 0.6667}
augment:
  scale_range: [0.6, 1.6]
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
epochs: 4
samples_per_epoch: 300
batch_size: 8
lr: 3.0e-4
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 0
early_stopping_metric: miou
seed: 0
num_workers: 0
device: auto
