# The paper's recipe (Pegasus-Mini, ROBIO 2021, Sec. IV-C): garden (box labels) + Cityscapes,
# weighted 2:1, the first 100 garden images validate; 640x480 crops, flip p=0.5, rotation +-5 deg;
# Adam lr 1e-5, batch 8, 150 epochs, L2 regularisation, early stopping.
model: erfnet_pegasus
input_height_px: 480
input_width_px: 640
data:
  - {kind: voc, root: data/garden/images, annotations: data/garden/annotations, weight: 2.0,
     use: split, val_first: 100}
  - {kind: cityscapes, root: data/cityscapes, split: train, weight: 1.0}
augment: {scale_range: [1.0, 1.0], hflip_p: 0.5, rotate_deg: 5.0}
epochs: 150
batch_size: 8
lr: 1.0e-5
weight_decay: 1.0e-4
lr_schedule: constant
early_stopping_patience: 10
early_stopping_metric: val_loss
