# SK10 -> NS on the synthetic world (CPU): SemanticKITTI-format source, nuScenes-format target whose held-out
# test scene is scene-0103 (official val = the paper split's test).
name: sk10_to_ns_synthetic
taxonomy: common10
source:
  dataset: semantickitti
  simulate: {presets: [demo]}
  train_split: all
target:
  dataset: nuscenes
  simulate: {presets: [demo]}
  train: [scene-0061, scene-0553, scene-0655, scene-0757]
  test: [scene-0103]
prepare: {presets: [demo]}
models2d:
  presets: [demo]
  modalities: [intensity, depth, normals]
fusion: {presets: [demo]}
models3d: {presets: [demo]}
