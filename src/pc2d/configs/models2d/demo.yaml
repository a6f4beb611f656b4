# The CPU demo: EfficientNet-Lite0 from its ImageNet weights (3.1M parameters, shipped by a pip package; the
# paper also starts from ImageNet backbones) with an all-MLP decoder, 256x128 crops of 512x256 random demo views,
# 250 iterations, one DataLoader worker rendering views while the main process trains (on 2 free cores 60
# iterations take 46 s instead of 62 s). Held-out source views after 300 iterations (world seed 0): intensity
# 29.5, depth 30.0, normals 40.3 mIoU; SegFormer-b0 from scratch, normals, 60 iterations: 17.8.
# A short run, so no backbone lr multiplier and a larger learning rate than the paper's.
model:
  name: efficientnet-lite0
  pretrained: imagenet
optim:
  lr: 6.0e-4
  backbone_lr_mult: 1.0
  grad_clip: 1.0
augment:
  crop_height: 128
  crop_width: 256
data:
  pc2d_preset: demo
  val_views: 32
  num_workers: 1
batch_size: 4
class_balance: true  # short from-scratch runs on mostly-road views learn little else (see Train2DConfig)
# Beyond the paper: each class's fusion weight goes to the members that recognise it on held-out source views
# (flat ground classes to intensity; depth and normals cannot tell them apart): pseudo-labels 19.2 -> 20.4 mIoU.
member_class_weights: val_iou
iterations: 250
checkpoint_every: 100
val_every: 0
log_every: 10
