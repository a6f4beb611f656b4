# Tests: a few seconds on 2 CPU cores. Coarse voxels, the narrowest network, xyz in the features.
data:
  split: all
  voxel_size: 0.2
  features: intensity_xyz
model:
  arch: minkunet-w8-tiny
  stem_kernel: 3
  bn_momentum: 0.1
epochs: 4
finetune_iterations: 10
batch_size: 2
lr: 0.01
warmup_iterations: 5
log_every: 5
checkpoint_every: 10
threads: 1  # tests share the cores with other jobs
