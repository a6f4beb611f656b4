# The CPU demo: SegFormer-b0 (3.7M parameters, from scratch) on 256x128 views, about a minute per modality
# on 2 cores. From scratch, so no backbone lr multiplier and a larger learning rate than the paper's.
model:
  name: segformer-b0
optim:
  lr: 1.0e-3
  backbone_lr_mult: 1.0
  grad_clip: 1.0
augment:
  crop_height: 128
  crop_width: 256
data:
  pc2d_preset: demo
  val_views: 32
batch_size: 4
iterations: 400
checkpoint_every: 200
val_every: 0
log_every: 10
