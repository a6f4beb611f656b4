# Tests and smoke runs: a SegFormer with hidden sizes [8,16,32,64] (about 0.1M parameters) on 64x32 crops;
# a few hundred iterations take seconds on a laptop CPU. From scratch, so no backbone lr multiplier and a
# larger learning rate than the paper's (which fine-tunes ImageNet-pretrained backbones).
model:
  name: segformer-b0
  arch:
    hidden_sizes: [8, 16, 32, 64]
    depths: [1, 1, 1, 1]
    num_attention_heads: [1, 1, 2, 2]
    decoder_hidden_size: 32
optim:
  lr: 5.0e-3
  backbone_lr_mult: 1.0
  grad_clip: 1.0
augment:
  crop_height: 32
  crop_width: 64
data:
  pc2d_preset: tiny
  val_views: 16
batch_size: 4
iterations: 300
checkpoint_every: 100
val_every: 0
log_every: 10
