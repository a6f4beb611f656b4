# CPU demo: half-resolution views (512x256), the authors' family proportions at a tenth of their counts.
views:
  width: 512
  height: 256
  counts: {car: 8, conic: 8, top: 2, bottom: 2}
length: 1200  # random views (scene, family, anchor pose drawn per sample): 300 iterations x batch 4
val_counts: {car: 2, conic: 2, top: 1, bottom: 1}
voxel_size: 0.05
cache_scenes: 8  # every demo source scene stays in memory: random batches would reload them otherwise
# Beyond the authors (they train empty pixels as background): empty pixels are ignored, so class 0 means only
# the points of unmapped classes (buildings, poles, fences). With empty pixels in it, class 0 is most of every
# view and the class-balanced loss weights it least: the short CPU runs then call target buildings car or
# vegetation, and fine-tuning learns those labels. Pseudo-labels 20.4 -> 18.8 mIoU, fine-tuned 17.7 -> 20.4.
render: {empty_label: ignore}
