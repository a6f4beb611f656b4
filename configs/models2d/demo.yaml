# The CPU demo: SegFormer-b0 (3.7M parameters, from scratch), 256x128 crops of 512x256 random demo views, 300
# iterations: about 95 s per modality on 2 free cores (val mIoU 0.13-0.22 on held-out source views).
# From scratch, so no backbone lr multiplier and a larger learning rate than the paper's.
model:
  name: segformer-b0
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
batch_size: 4
class_balance: true  # short from-scratch runs on mostly-road views learn little else (see Train2DConfig)
# Beyond the paper: each class's fusion weight goes to the members that recognise it on held-out source views
# (flat ground classes to intensity; depth and normals cannot tell them apart): pseudo-labels 19.2 -> 20.4 mIoU.
member_class_weights: val_iou
iterations: 300
checkpoint_every: 100
val_every: 0
log_every: 10
