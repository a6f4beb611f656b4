# `pc2d demo`: the paper's NS -> SK10 setting on the synthetic world, sized for a 2-core CPU (<= 15 min).
# Source: a nuScenes-format world (HDL-32, downtown); target: a SemanticKITTI-format world (HDL-64, suburbs),
# trained on sequences 00 and 01; settings are chosen on the validation sequence 10 (and world seeds 0-2); the
# test sequence 08 is scored once per run.
name: demo
taxonomy: common10
source:
  dataset: nuscenes
  simulate: {presets: [demo]}
  train_split: all
target:
  dataset: semantickitti
  simulate: {presets: [demo]}
  train: ["00", "01"]
  val: ["10"]
  test: ["08"]
prepare: {presets: [demo]}
models2d:
  presets: [demo]
  modalities: [intensity, depth, normals]
fusion: {presets: [demo]}
models3d: {presets: [demo]}
