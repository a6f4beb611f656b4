# The paper's SK10 -> NS (Table UDA, mIoU 47.9): real SemanticKITTI as the source, real nuScenes as the target
# (paper split: first 630 train scenes for training, official val as test). GPU work.
name: sk10_to_ns
device: cuda
taxonomy: common10
source:
  dataset: semantickitti
  root: data/semantickitti/dataset
  train_split: train
target:
  dataset: nuscenes
  root: data/nuscenes
  train_split: train
  test_split: test
prepare: {presets: [paper]}
models2d:
  presets: [paper]
  modalities: [intensity, depth, normals]
fusion: {presets: [paper]}
models3d: {presets: [paper]}
