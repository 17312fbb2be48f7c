# Your own site, in minutes: box-label a few dozen photos of your trail (LabelImg, CVAT, Label
# Studio: Pascal VOC XML here; `coco` or `yolo` work the same: class `path`, and optionally
# `grass` and `sky`) and fine-tune the bundled model on them, with simulated photographic garden
# frames and CamVid mixed in so that it forgets nothing else. Relative paths start at
# `trailnav train --data-root DIR`:
#
#   DIR/site/images/*.jpg            your photos
#   DIR/site/annotations/*.xml       their boxes
#   DIR/sim/photo/                   trailnav generate --domain garden --look photo --n 1200
#                                        --seed 3 --out DIR/sim/photo --negative-boxes
#   DIR/camvid/train/{images,labels} CamVid (SegNet tutorial copy); delete its entry if you
#                                    have none
#
#   trailnav train --config site --data-root DIR --out runs/site
#   trailnav export --checkpoint runs/site/best.pt --out runs/site/model_fp32.onnx \
#       --int8 --int8-out runs/site/model_int8.onnx --calibration DIR/site/images
#
# 4 epochs of 300 draws (150 steps of 8) take under 3 minutes on a 2-core CPU. There is no
# validation set (best.pt is the last epoch): measure on photos you did not label, e.g.
# `trailnav eval --model runs/site/model_int8.onnx --data MORE_PHOTOS --kind labelme`.
# Copy this file to change it (`trailnav train --config my_site.yaml`).
model: efficientnet_lite0_fpn
init: bundled
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: site/images, annotations: site/annotations, weight: 2.0}
  - {kind: voc, root: sim/photo/images, annotations: sim/photo/annotations, weight: 0.5}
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
