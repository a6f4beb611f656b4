# Smoke test of every stage in a few minutes (tests): tiny worlds, tiny models, few views.
name: tiny
taxonomy: common10
source:
  dataset: nuscenes
  simulate: {presets: [tiny]}
  train_split: all
target:
  dataset: semantickitti
  simulate: {presets: [tiny], overrides: ['sequences=["00","10","08"]']}
  train: ["00"]
  val: ["10"]
  test: ["08"]
prepare: {presets: [tiny]}
models2d:
  presets: [tiny]
  modalities: [intensity, depth, normals]
fusion: {presets: [tiny]}
models3d: {presets: [tiny]}
