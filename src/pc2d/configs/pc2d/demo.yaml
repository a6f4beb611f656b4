# CPU demo: quarter-resolution views (256x128; the paper: 1024x512), the authors' family proportions at a tenth of
# their counts. A 2D training crop is then the whole view: normals member on world seed 0, 250 iterations, held-out
# source views: 36.3 mIoU with 128x256 crops of 512x256 views, 43.6 at 256x128 (car 20 -> 28, sidewalk 41 -> 52).
views:
  width: 256
  height: 128
  counts: {car: 8, conic: 8, top: 2, bottom: 2}
length: 1200  # random views (scene, family, anchor pose drawn per sample): 300 iterations x batch 4
val_counts: {car: 2, conic: 2, top: 1, bottom: 1}
# One point per 5 cm voxel in the 2D training renders (the paper renders every point; the pseudo-labelling renders
# every target point). Measured on validation 10, world seeds 0-2, fine-tuned: every point rendered -2.4 +- 2.1
# (-4.7 / -2.0 / -0.5), worse on every seed (benchmarks/results/demo_settings_every_point.json); one point per
# 10 cm voxel -0.7 +- 3.8 (-0.6 / -4.4 / +3.1), 2D training CPU -20 % (demo_settings_voxel_10cm.json).
voxel_size: 0.05
cache_scenes: 8  # every demo source scene stays in memory: random batches would reload them otherwise
# Beyond the authors (they train empty pixels as background): empty pixels are ignored, so class 0 means only
# the points of unmapped classes (buildings, poles, fences). With empty pixels in it, class 0 is most of every
# view and the class-balanced loss weights it least: the short CPU runs then call target buildings car or
# vegetation, and fine-tuning learns those labels. Pseudo-labels 20.4 -> 18.8 mIoU, fine-tuned 17.7 -> 20.4.
# On today's world, fine-tuned on validation 10, seeds 0-2: empty pixels as background -2.7 +- 0.4, worse on
# every seed (benchmarks/results/demo_settings_levers.json).
# Beyond the paper (whose renderer's normals frame is unknown; the authors' visualiser uses world components): normals
# in the heading frame (pc2d.render.modalities), the world frame turned about the vertical to each camera's heading.
# A scene's world frame is its recording's: the demo's source streets run along world y, its target's along x, so
# in the world frame every wall and vehicle side changes colour between the two datasets. Chosen on validation 10,
# world seeds 0-2, each seed's 2D members trained in each frame: pseudo-labels of 10 (benchmarks/fusion_settings.py,
# benchmarks/results/fusion_settings_normals_{world,heading}.json) 27.5 / 45.5 / 39.7 mIoU in the world frame,
# 37.6 / 47.6 / 42.5 in the heading frame; fine-tuned on 10 +0.7 +- 0.8, on every seed, within one run's noise
# (benchmarks/results/demo_avx512_epyc_b3e6481.json against demo_avx512_epyc_085581a.json).
render: {empty_label: ignore, normals_frame: heading}
