# The CPU demo: about a minute per training on the synthetic demo data (2 cores).
data:
  split: all
  voxel_size: 0.1
  features: intensity
  max_points: 60000
model:
  arch: minkunet-w16-small
  stem_kernel: 3
  bn_momentum: 0.1
epochs: 3
finetune_iterations: 40
batch_size: 2
lr: 0.004
warmup_iterations: 20
log_every: 10
checkpoint_every: 50
