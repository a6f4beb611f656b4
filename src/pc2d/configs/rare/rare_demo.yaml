# Rare classes, the CPU demo (wall and CPU time per stage over world seeds 0-2: benchmarks/results/rare.json).
# A nuScenes-format source (2 scenes) for PC2D pre-training, a SemanticKITTI-format camera world (160 images +
# masks, the stand-in for Mapillary Vistas) and a SemanticKITTI-format target scored on traffic signs: the test
# part, three 60-scan scenes of sequence 08 (180 scans, ~12.7k traffic-sign points on the world before commit
# 8ccb33d: one scene, 2.8k points, made the IoU swing by 10 points between equal settings), and the validation
# part, sequence 10 alike, where the settings are chosen. 256x128 views; a half-width SegFormer-b0 (0.9M
# parameters).
# Why the settings (measured on the world before commit 8ccb33d; see the rare-class report):
# - class_balance: with plain CE a 300-step model never predicts a sign (0.5 % of the crop pixels): 0 % sign IoU
#   even on held-out camera images; 1/sqrt-weighted CE gives 45 % there after 150 steps.
# - occlusion zbuffer, car views for both arms: the accumulated target holds the smear of the moving car that
#   drives ahead in the ego lane, right on the car views' camera path; the surfel mesh then hides everything
#   beyond 0.5 m from those views (a sign point passed the test in 0.06 of its 1.1 car views within 1-30 m),
#   so car views voted on almost nothing. The point z-buffer keeps them. Conic/top/bottom views (never seen by
#   a model fine-tuned on camera images) outvote the car views on sign points (method 4.6 -> 0.0 IoU), so both
#   arms use the same 60 car views per scene (authors' [1, 30] m depth crop) and differ only in their 2D model.
# - fine-tuning with the authors' backbone lr multiplier 0.1; equal camera iterations for both arms.
seed: 0
model:
  name: segformer-b0
  arch: {hidden_sizes: [16, 32, 80, 128], num_attention_heads: [1, 2, 5, 8], decoder_hidden_size: 128}
source:
  format: nuscenes
  preset: demo
  seed: 1
  overrides: ["sequences=[scene-0061,scene-0553]"]
target:
  format: semantickitti
  preset: demo
  seed: 2
  overrides: ["sequences=['10','08']", "num_scans=180", "camera.every=1"]  # colourisation reads every image
val: ['10']  # the validation part; 08 is the test part
camera_world:
  format: semantickitti
  preset: demo
  seed: 3
  overrides: ["sequences=['00','01']", "num_scans=80"]
camera: {scale_min: 1.0, scale_max: 2.0, focus_classes: [traffic_sign], focus_prob: 0.5}
scenes_preset: demo
pc2d_preset: demo
pc2d:
  length: 100000
  views: {width: 256, height: 128, hfov_deg: 60.0}
  voxel_size: 0.1  # render one point per 10 cm voxel: views stay dense, rendering 4x cheaper
  render: {empty_label: background}  # as measured (the main demo's preset ignores empty pixels)
# Train2DConfig keys (models2d) of the three 2D runs, on top of rare.config.train_2d_defaults
pretrain: {iterations: 1200, batch_size: 4, optim: {lr: 6.0e-4, backbone_lr_mult: 1.0},
           freeze_first_stage: false, class_balance: true, log_every: 100}
baseline_train: {iterations: 900, batch_size: 4, optim: {lr: 6.0e-4, backbone_lr_mult: 1.0},
                 freeze_first_stage: false, class_balance: true, log_every: 100}
finetune: {iterations: 900, batch_size: 4, optim: {lr: 6.0e-4, backbone_lr_mult: 0.1},
           freeze_first_stage: true, class_balance: true, log_every: 100}
fusion_preset: demo
baseline:
  fusion: {counts: {car: 60, conic: 0, top: 0, bottom: 0}, occlusion: zbuffer}  # the earlier method: car views
method:
  fusion: {counts: {car: 60, conic: 0, top: 0, bottom: 0}, occlusion: zbuffer}
