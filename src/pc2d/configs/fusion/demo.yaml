# CPU demo: 240 views per scene (at 256x128: the size the demo's 2D models are trained at, pc2d/demo), fed to the
# 2D models at 2x as the authors' mmseg test pipeline does (the paper: 1000 views per scene). Chosen on validation
# 10 over world seeds 0-2, with the 300 fine-tuning iterations of models3d/demo (benchmarks/fusion_settings.py:
# pseudo-labels of 10 +4.8 +- 6.5 over 60 views at 1x; benchmarks/demo_settings.py: fine-tuned +2.9 +- 0.2).
# Measured since, not chosen: 2x lies beyond the 2D training's random resize (0.75-1.5,
# models2d/demo); 240 views at 1.5x against 2x, pseudo-labels of 10 +1.2 +- 1.9 (-0.3 / +3.4 / +0.5), not on every
# seed (benchmarks/results/fusion_settings_scale.json, the demo of benchmarks/results/demo_avx512_epyc_61e3f74.json);
# fine-tuned on 10 -0.5 +- 1.5 (-2.3 / +0.3 / +0.3; benchmarks/results/demo_settings_scale.json). A 2D training
# resize up to 2.5x instead (models2d/demo augment.scale_max): -1.9 +- 1.4, worse on every seed
# (benchmarks/results/demo_settings_resize.json).
counts: {car: 96, conic: 96, top: 24, bottom: 24}
infer_scale: 2.0
batch_size: 6
# For time: the 2D members' inference in bf16 autocast where the CPU computes bf16 natively (AVX512-BF16, AMX),
# fp32 elsewhere (emulated bf16 is many times slower; pc2d.runtime.autocast_dtype). Pseudo-labels of validation 10
# on a CPU with AVX512-BF16, seeds 0-2, against fp32: +0.0 +- 0.3 (+0.3 / +0.1 / -0.3), within the spread, in
# 43-46 s of sequence 10's pseudo-labelling and scoring against 50-62 s
# (benchmarks/results/fusion_settings_bf16.json).
amp: bf16-native
# The surfel mesh with the paper's 0.5 m margin (fusion defaults). Measured on validation 10, seeds 0-2, pseudo-labels
# of the 240 views at 2x: the z-buffer -0.9 +- 0.4, worse on every seed; margin 0.25 m +0.1 +- 0.3, 1 m -0.8 +- 0.3
# (benchmarks/results/fusion_settings_occlusion.json).
occlusion: mesh
# Beyond the paper (MMods votes with every modality): the depth member is left out of the vote. Chosen on the
# validation sequence 10 of world seeds 0-2 (pseudo-labels of 10 scored against its labels): the depth member
# alone scores 13.7 / 13.1 / 11.3 mIoU there and calls most cars truck and most sidewalk road; the vote of all
# three 22.5 / 14.6 / 14.8, of intensity and normals 26.8 / 16.2 / 18.1 (benchmarks/fusion_settings.py).
# An experiment trains only the members that vote (pipeline.experiment.trained_modalities): no depth member.
modalities: [intensity, normals]
# Beyond the paper (which labels with the 2D vote alone): the source-only MinkUNet's class distribution mixed into
# each seen point's vote at weight 0.125 (pc2d.fusion.prior; the experiment gives it the source-only model).
# Chosen on validation 10 over world seeds 0-2 (benchmarks/demo_settings.py, demo_settings_3d_prior.json):
# fine-tuned +2.8 +- 3.1 (+5.8 / +2.9 / -0.4) at 0.125, +2.2 +- 1.9 at 0.0625, +1.8 +- 3.2 at 0.25, -4.9 +- 4.0 at 0.5.
prior_weight: 0.125
