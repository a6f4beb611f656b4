# The CPU demo: 60 iterations per training (pre-training and fine-tuning alike), about 2 s each on the
# synthetic demo scans (~50k points) on 2 shared cores. Real datasets want the paper preset on a GPU.
data:
  split: all
  voxel_size: 0.15
  features: intensity
  max_points: 60000
model:
  arch: minkunet-w16-small
  stem_kernel: 3
  bn_momentum: 0.1
iterations: 60
batch_size: 2
lr: 0.01
warmup_iterations: 10
log_every: 10
checkpoint_every: 30
