# The paper's NS -> SK10 (Table UDA, mIoU 49.4): real nuScenes (with lidarseg merged in) as the source,
# real SemanticKITTI as the target (train 00-07, 09; test 08). GPU work: Mask2Former-Swin per modality,
# 1000 inference views per scene and modality, MinkUNet34-w32 (36 source epochs, 10k fine-tuning iterations).
name: ns2sk10
device: cuda
taxonomy: common10
source:
  dataset: nuscenes
  root: data/nuscenes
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
ablation: {camera_render: intensity}  # stage (a) of `pc2d ablate`: IV24 ran its camera model on intensity renders
