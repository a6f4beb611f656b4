# The paper's 3D stage (§4.2): MinkowskiNet-32 in mmdet3d's default settings, i.e. mmdet3d's MinkUNet34-w32
# (docs/paper-fidelity.md, "3D model"): its layout (two 3x3x3 stem convs, width-keeping strided convs), 0.05 m
# voxels, its 4 input channels (x, y, z in metres and the intensity, here per-scan equalised so that the
# source's and the target's sensors agree), 36 source epochs ("3 x 12"), then 10k fine-tuning iterations at
# batch 4 on the target pseudo-labels.
# Batch and learning rate as mmdet3d's SemanticKITTI config: 8 GPUs x 2 scans = 16 at AdamW lr 0.008, scaled
# linearly to the run's total batch (torchrun --nproc-per-node 8: lr 0.008; one GPU: 0.001). Fine-tuning at the
# paper's batch 4 (one process; under torchrun set finetune_batch_size so that it x processes = 4): lr 0.002.
# The paper gives no fine-tuning learning rate, so this is the same rule [I].
# Schedule as mmdet3d's 3x (wd 0.01, eps 5e-6, linear warm-up over 125 iterations, cosine to 1e-5). GPU work.
data:
  split: train
  voxel_size: 0.05
  features: xyz_intensity
model:
  arch: minkunet34-w32
  layout: mmdet3d
  stem_kernel: 3
epochs: 36
finetune_iterations: 10000
batch_size: 2
finetune_batch_size: 4
optimizer: adamw
lr: 0.008
lr_base_batch: 16
weight_decay: 0.01
adam_eps: 5.0e-6
warmup_iterations: 125
min_lr: 1.0e-5
num_workers: 4
log_every: 50
checkpoint_every: 1000
