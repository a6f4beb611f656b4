# The authors' setting (official-facts §5): Mask2Former with a Swin backbone in mmseg, 1024x512 crops, batch 8,
# AdamW lr 1e-4 / wd 0.05, poly(0.9) by iteration, backbone lr x0.1, grad clip 0.01, 90k iterations as in
# their configs (the paper says 70k: iterations=70000). GPU work: run it under torchrun, e.g.
#   torchrun --nproc-per-node 2 -m pc2d.cli train-2d --preset paper batch_size=4 ...  (2 x 4 = 8)
# The Swin size behind the paper's numbers is unknown; large fits the authors' large-GPU runs.
# Weights: the authors started from ImageNet Swin backbones. `pretrained` loads a whole transformers
# Mask2Former checkpoint (local folder or hub id; the class head is re-initialised for the taxonomy);
# set model.pretrained=null to train from scratch.
model:
  name: mask2former-swin-large
  pretrained: facebook/mask2former-swin-large-cityscapes-semantic
optim:
  lr: 1.0e-4
  weight_decay: 0.05
  backbone_lr_mult: 0.1
  poly_power: 0.9
  grad_clip: 0.01
augment:
  crop_height: 512
  crop_width: 1024
  scale_min: 0.5
  scale_max: 2.0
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
