# The CPU demo: SegFormer-b0 (3.7M parameters, from scratch), 256x128 crops of the 512x256 demo views, 300
# iterations: 136 s of one-thread CPU time per modality on the demo world (val mIoU about 0.16 for intensity).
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
iterations: 300
checkpoint_every: 100
val_every: 0
log_every: 10
