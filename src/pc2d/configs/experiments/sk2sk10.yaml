# The paper's in-domain SK -> SK10 (the ablation's "SK-trained" column): PC2D models trained on views of real
# SemanticKITTI's training sequences (00-07, 09), applied to its sequence 08. The ablation (`pc2d ablate`)
# scores their pseudo-labels; the methods after it compare with the source-only model trained on 00-07, 09.
# GPU work, the paper presets of every stage, as ns2sk10.
name: sk2sk10
device: cuda
taxonomy: common10
source:
  dataset: semantickitti
  root: data/semantickitti/dataset
  train_split: train
target:
  dataset: semantickitti
  root: data/semantickitti/dataset
  train_split: test
  test_split: test
prepare: {presets: [paper]}
models2d:
  presets: [paper]
  modalities: [intensity, depth, normals]
fusion: {presets: [paper]}
models3d: {presets: [paper]}
# the paper's ablation subset: the first 1800 scans of 08, 30 scenes of 60 (scenes:scans_per_scene)
ablation: {max_scenes: 30, camera_render: intensity}  # stage (a): IV24 ran its camera model on intensity renders
