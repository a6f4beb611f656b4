# The paper's SL -> SK19 (Table UDA, mIoU 28.2): SynLiDAR (with the KISS-ICP poses of SynLiDAR_with_poses) as
# the source, real SemanticKITTI as the target, 19 classes. GPU work.
name: sl2sk19
device: cuda
taxonomy: sk19
source:
  dataset: synlidar
  root: data/synlidar
  train_split: train
target:
  dataset: semantickitti
  root: data/semantickitti/dataset
  train_split: train
  test_split: test
prepare: {presets: [paper]}
models2d:
  presets: [paper]
  modalities: [intensity, depth, normals]
fusion: {presets: [paper]}
models3d: {presets: [paper]}
