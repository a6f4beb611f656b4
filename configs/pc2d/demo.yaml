# CPU demo: half-resolution views (512x256), the authors' family proportions at a tenth of their counts.
views:
  width: 512
  height: 256
  counts: {car: 8, conic: 8, top: 2, bottom: 2}
length: 1200  # random views (scene, family, anchor pose drawn per sample): 300 iterations x batch 4
val_counts: {car: 2, conic: 2, top: 1, bottom: 1}
voxel_size: 0.05
cache_scenes: 8  # every demo source scene stays in memory: random batches would reload them otherwise
