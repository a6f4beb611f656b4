# Rare classes, the CPU demo, sized for 15 minutes on 2 free cores (a full run used 909 s of CPU time; its
# wall time was 28 min on a machine shared with other jobs at load 6-17). A nuScenes-format source (2 scenes)
# for PC2D pre-training, a SemanticKITTI-format camera world (160 images + masks, the stand-in for Mapillary
# Vistas) and one 60-scan SemanticKITTI-format target scene scored on traffic signs. 256x128 views; a half-width
# SegFormer-b0 (0.9M parameters, 2.5x faster per step than b0 on this CPU) so that each run gets 300 steps.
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
  overrides: ["sequences=['08']", "num_scans=60"]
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
pretrain: {iterations: 300, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: false}
baseline_train: {iterations: 300, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: false}
finetune: {iterations: 300, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: true}
fusion_preset: demo
baseline:
  fusion: {counts: {car: 60, conic: 0, top: 0, bottom: 0}}  # the earlier method: car views only
method:
  fusion: {counts: {car: 24, conic: 24, top: 6, bottom: 6}}
