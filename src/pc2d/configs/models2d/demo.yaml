# The CPU demo: EfficientNet-Lite0 from its ImageNet weights (3.1M parameters, shipped by a pip package; the
# paper also starts from ImageNet backbones) with an all-MLP decoder, trained on whole 256x128 random demo views
# (random resize 0.75-1.5, then a 256x128 crop or pad), 250 iterations, one DataLoader worker rendering views while
# the main process trains. SegFormer-b0 from scratch, normals, 60 iterations: 17.8 mIoU on held-out views.
# A short run, so no backbone lr multiplier and a larger learning rate than the paper's.
model:
  name: efficientnet-lite0
  pretrained: imagenet
optim:
  # Chosen on world seeds 0-2: against 6e-4 (the demo before), held-out source views +3-7 mIoU on every seed and
  # fine-tuned on validation 10 +2.1 +- 4.7, not on every seed (1.2e-3: +3-6 and +1.1 +- 5.3;
  # benchmarks/results/demo_settings_2d_lr.json)
  # Twice it, 4.8e-3: -2.8 +- 1.9, worse on every seed, the members too (demo_settings_2d_lr_4_8e_3.json).
  lr: 2.4e-3
  backbone_lr_mult: 1.0
  grad_clip: 1.0
augment:
  crop_height: 128
  crop_width: 256
  scale_min: 0.75
  scale_max: 1.5
data:
  pc2d_preset: demo
  val_views: 32
  num_workers: 1
batch_size: 4
class_balance: true  # short from-scratch runs on mostly-road views learn little else (see Train2DConfig)
# Beyond the paper: each class's fusion weight goes to the members that recognise it on held-out source views
# (flat ground classes to intensity; depth and normals cannot tell them apart): pseudo-labels 19.2 -> 20.4 mIoU.
# On today's world, fine-tuned on validation 10, seeds 0-2: one weight per member instead -0.7 +- 0.9, worse on
# two seeds (benchmarks/results/demo_settings_levers.json).
member_class_weights: val_iou
# 175 iterations instead: fine-tuned on validation 10 -1.3 +- 0.4, worse on every seed, for a third less 2D training
# CPU (benchmarks/results/demo_settings_2d_fewer_iterations.json); 375 on an earlier world: the members +3-6 mIoU
# on held-out source views, fine-tuned -2.1 (demo_settings_2d_iterations.json).
iterations: 250
checkpoint_every: 100
val_every: 0
log_every: 10
