# The authors' setting (docs/paper-fidelity.md, "2D model" and "2D training"): Mask2Former with a Swin backbone
# in mmseg, batch 8, AdamW lr 1e-4 / wd 0.05 (none on norms, position tables and queries), poly(0.9) by
# iteration, backbone lr x0.1, grad clip 0.01. Iterations: 90k, the authors' configs and their released
# checkpoint (iter_90000); the paper's text says 70k (iterations=70000), but 90k is what produced the released
# model, and at batch 8 it is ~1.8 passes over the 400k views (70k: ~1.4). GPU work: run it under torchrun, e.g.
#   torchrun --nproc-per-node 2 -m pc2d.cli train-2d --preset paper batch_size=4 ...  (2 x 4 = 8)
# The Swin size behind the paper's numbers is unknown; large fits the authors' large-GPU runs.
# Weights as the authors': the Swin backbone from ImageNet (Swin-L: IN-22k at 384), the pixel decoder and the
# transformer decoder from scratch. `backbone_pretrained` takes the transformers checkpoint of the backbone (a
# hub id, a save_pretrained folder or a state-dict file; for Swin-T/S use model.name=mask2former-swin-tiny and
# microsoft/swin-tiny-patch4-window7-224). The alternative of a whole Cityscapes-trained Mask2Former is the
# extra preset `paper_cityscapes` (presets [paper, paper_cityscapes]). See docs/paper-fidelity.md.
model:
  name: mask2former-swin-large
  pretrained: null
  backbone_pretrained: microsoft/swin-large-patch4-window12-384-in22k
optim:
  lr: 1.0e-4
  weight_decay: 0.05
  backbone_lr_mult: 0.1
  poly_power: 0.9
  grad_clip: 0.01
  no_decay: mmseg
# mmseg's pipeline as the authors': RandomResize of 2048x1024 by a ratio in [0.5, 2] (1-4x the 1024x512 render),
# RandomCrop 512x1024 redrawn while one class covers 75 % of it, flip 0.5, PhotoMetricDistortion (with its hue
# jitter and random contrast position) on every modality (depth and normals too).
augment:
  crop_height: 512
  crop_width: 1024
  resize_scale: [2048, 1024]
  scale_min: 0.5
  scale_max: 2.0
  cat_max_ratio: 0.75
  flip: 0.5
  photometric_modalities: [intensity, depth, normals, rgb]
  photometric: mmseg
data:
  pc2d_preset: paper
  num_workers: 8
  val_views: 500
batch_size: 8
iterations: 90000
checkpoint_every: 5000
val_every: 10000
log_every: 50
amp: auto
