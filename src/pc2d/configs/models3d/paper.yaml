# The paper's 3D stage (§4.2): MinkowskiNet-32 in mmdet3d's default settings (MinkUNet34-w32, 0.05 m voxels),
# 36 source epochs ("3 x 12"), then 10k fine-tuning iterations at batch 4 on the target pseudo-labels.
# Optimiser as mmdet3d's schedule-3x (AdamW lr 0.008, wd 0.01, eps 5e-6, linear warm-up, cosine to 1e-5);
# the paper gives no fine-tuning learning rate, so the same schedule is used there [I]. GPU work.
data:
  split: train
  voxel_size: 0.05
  features: intensity
model:
  arch: minkunet34-w32
  stem_kernel: 5
epochs: 36
finetune_iterations: 10000
batch_size: 4
optimizer: adamw
lr: 0.008
weight_decay: 0.01
adam_eps: 5.0e-6
warmup_iterations: 125
min_lr: 1.0e-5
num_workers: 4
log_every: 50
checkpoint_every: 1000
