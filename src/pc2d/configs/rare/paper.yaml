# Rare classes on real data (paper §4.6, GPU): nuScenes source for PC2D pre-training, Mapillary Vistas v1.2 for
# the 2D traffic-sign labels, SemanticKITTI target scored on the first 1800 scans of sequence 08 (30 scenes of
# 60 scans). Set the three roots to your copies. The Swin size of the paper is unknown (docs/paper-fidelity.md).
seed: 0
device: cuda
# Swin-T from its ImageNet-1k backbone (decoders from scratch), as the authors' 2D models (docs/paper-fidelity.md)
model:
  name: mask2former-swin-tiny
  pretrained: null
  backbone_pretrained: microsoft/swin-tiny-patch4-window7-224
source:
  format: nuscenes
  root: data/nuscenes
  scenes: {split: train}
target:
  format: semantickitti
  root: data/semantickitti/dataset
  scenes: {sequences: ["08"]}
camera:
  format: mapillary
  root: data/mapillary
  split: training
scenes_preset: paper
pc2d_preset: paper
pc2d:
  length: 400000  # paper §4.2: 400k samples per modality
# Train2DConfig keys (models2d) of the three 2D runs, on top of rare.config.train_2d_defaults
# PC2D pre-training with the 2D training augmentations of models2d/paper (mmseg's resize, crop, flip, photometric)
pretrain: {iterations: 90000, batch_size: 8, optim: {lr: 1.0e-4, backbone_lr_mult: 0.1},
           freeze_first_stage: false, data: {num_workers: 8},
           augment: {resize_scale: [2048, 1024], scale_min: 0.5, scale_max: 2.0, cat_max_ratio: 0.75, flip: 0.5,
                     photometric: mmseg, photometric_modalities: [rgb]}}
baseline_train: {iterations: 90000, batch_size: 8, optim: {lr: 1.0e-4, backbone_lr_mult: 0.1},
                 freeze_first_stage: false, data: {num_workers: 8}}
finetune: {iterations: 10000, batch_size: 8, optim: {lr: 1.0e-4, backbone_lr_mult: 0.1},
           freeze_first_stage: true, data: {num_workers: 8}}
fusion_preset: paper
baseline:
  fusion: {counts: {car: 1000, conic: 0, top: 0, bottom: 0}}  # the earlier method: car views only
method:
  fusion: {counts: {car: 250, conic: 250, top: 250, bottom: 250}}
max_target_scenes: 30
