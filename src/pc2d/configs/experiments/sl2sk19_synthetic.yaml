# SL -> SK19 on the synthetic world (CPU): SynLiDAR-format source, SemanticKITTI-format target, 19 classes.
name: sl2sk19_synthetic
taxonomy: sk19
source:
  dataset: synlidar
  simulate: {presets: [demo]}
  train_split: all
target:
  dataset: semantickitti
  simulate: {presets: [demo]}
  train: ["00", "01"]
  test: ["08"]
prepare: {presets: [demo]}
models2d:
  presets: [demo]
  modalities: [intensity, depth, normals]
fusion: {presets: [demo]}
models3d: {presets: [demo]}
