# Your own site: an hour of your photos labelled with rectangles on the path (LabelImg, CVAT,
# Label Studio: Pascal VOC XML here; `coco` or `yolo` work the same) plus Cityscapes, the paper's
# recipe (garden : city = 2 : 1, the first images of the site set validate), started from
# trailnav's defaults. Relative paths start at `trailnav train --data-root DIR`:
#
#   DIR/site/images/*.jpg            your photos
#   DIR/site/annotations/*.xml       their boxes: class `path` (and optionally `grass`, `sky`)
#   DIR/cityscapes/leftImg8bit/train/<city>/*_leftImg8bit.png
#   DIR/cityscapes/gtFine/train/<city>/*_gtFine_labelIds.png
#
#   trailnav train --config site --data-root DIR --out runs/site
#   trailnav export --checkpoint runs/site/best.pt --out runs/site/model_fp32.onnx \
#       --int8 --int8-out runs/site/model_int8.onnx --calibration DIR/site/images
#
# Validation on box labels scores the labelled pixels only. Copy this file to change it
# (`trailnav train --config my_site.yaml`).
model: erfnet_pegasus_lite
input_height_px: 240
input_width_px: 320
data:
  - {kind: voc, root: site/images, annotations: site/annotations, weight: 2.0,
     use: split, val_first: 100}
  - {kind: cityscapes, root: cityscapes, split: train, weight: 1.0,
     pre_scale: 0.25}   # 2048x1024 frames to 512x256 before the 320x240 crop
augment:
  scale_range: [1.0, 1.5]
  hflip_p: 0.5
  rotate_deg: 5.0
  brightness: 0.25
  contrast: 0.4
  saturation: 0.4
  hue_deg: 10.0
  blur_p: 0.3
  noise_std: 8.0
  jpeg_p: 0.4
epochs: 30
samples_per_epoch: 2000
batch_size: 8
lr: 5.0e-4
weight_decay: 1.0e-4
lr_schedule: poly
early_stopping_patience: 5
early_stopping_metric: miou
seed: 0
num_workers: 2
device: auto
