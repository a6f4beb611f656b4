# Rare classes, tests: tiny worlds, 64x32 views, a few iterations per run (about a minute on 2 cores).
# The numbers mean nothing at this size; the run shows that both arms go end to end.
seed: 0
model:
  name: segformer-b0
  arch: {hidden_sizes: [16, 32, 64, 64], depths: [1, 1, 1, 1], num_attention_heads: [1, 1, 2, 2],
         decoder_hidden_size: 32}
source: {format: nuscenes, preset: tiny, seed: 1}
target: {format: semantickitti, preset: tiny, seed: 2, overrides: ['sequences=["10","00"]']}
val: ['10']  # scored apart from the test part, sequence 00
camera_world: {format: semantickitti, preset: tiny, seed: 3}
camera: {scale_min: 1.0, scale_max: 1.5, repeats: 100}
scenes_preset: tiny
pc2d_preset: tiny
pc2d:
  length: 1000
  views: {width: 64, height: 32, hfov_deg: 60.0}
# Train2DConfig keys (models2d) of the three 2D runs, on top of rare.config.train_2d_defaults
pretrain: {iterations: 12, batch_size: 4, optim: {lr: 1.0e-3, backbone_lr_mult: 1.0}, freeze_first_stage: false,
           log_every: 4, class_balance: true}
baseline_train: {iterations: 12, batch_size: 4, optim: {lr: 1.0e-3, backbone_lr_mult: 1.0},
                 freeze_first_stage: false, log_every: 4, class_balance: true}
finetune: {iterations: 12, batch_size: 4, optim: {lr: 1.0e-3, backbone_lr_mult: 1.0}, freeze_first_stage: true,
           log_every: 4, class_balance: true}
fusion_preset: tiny
baseline:
  fusion: {counts: {car: 4, conic: 0, top: 0, bottom: 0}, occlusion: zbuffer}
method:
  fusion: {counts: {car: 4, conic: 0, top: 0, bottom: 0}, occlusion: zbuffer}
