# CPU demo: quarter-resolution views (256x128; the paper: 1024x512), the authors' family proportions at a tenth of
# their counts. A 2D training crop is then the whole view: normals member on world seed 0, 250 iterations, held-out
# source views: 36.3 mIoU with 128x256 crops of 512x256 views, 43.6 at 256x128 (car 20 -> 28, sidewalk 41 -> 52).
views:
  width: 256
  height: 128
  counts: {car: 8, conic: 8, top: 2, bottom: 2}
length: 1200  # random views (scene, family, anchor pose drawn per sample): 300 iterations x batch 4
val_counts: {car: 2, conic: 2, top: 1, bottom: 1}
voxel_size: 0.05
cache_scenes: 8  # every demo source scene stays in memory: random batches would reload them otherwise
# Beyond the authors (they train empty pixels as background): empty pixels are ignored, so class 0 means only
# the points of unmapped classes (buildings, poles, fences). With empty pixels in it, class 0 is most of every
# view and the class-balanced loss weights it least: the short CPU runs then call target buildings car or
# vegetation, and fine-tuning learns those labels. Pseudo-labels 20.4 -> 18.8 mIoU, fine-tuned 17.7 -> 20.4.
# On today's world, fine-tuned on validation 10, seeds 0-2: empty pixels as background -2.7 +- 0.4, worse on
# every seed (benchmarks/results/demo_settings_levers.json).
render: {empty_label: ignore}
