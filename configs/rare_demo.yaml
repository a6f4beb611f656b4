# Rare classes, the CPU demo (at most 15 minutes on 2 cores): a nuScenes-format source (2 scenes) for PC2D
# pre-training, a SemanticKITTI-format camera world (160 images + masks, the stand-in for Mapillary Vistas)
# and one 60-scan SemanticKITTI-format target scene scored on traffic signs. 256x128 views, SegFormer-b0.
seed: 0
model: {name: segformer-b0}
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
# Measured per iteration on this CPU (batch 4, 256x128): about 1 s with rendering (pre-training), 0.7 s on
# camera crops; the three runs take about 10 of the 15 minutes.
pretrain: {iterations: 200, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: false}
baseline_train: {iterations: 250, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: false}
finetune: {iterations: 250, batch_size: 4, lr: 6.0e-4, backbone_lr_mult: 1.0, freeze_first_stage: true}
fusion_preset: demo
baseline:
  fusion: {counts: {car: 60, conic: 0, top: 0, bottom: 0}}  # the earlier method: car views only
method:
  fusion: {counts: {car: 24, conic: 24, top: 6, bottom: 6}}
