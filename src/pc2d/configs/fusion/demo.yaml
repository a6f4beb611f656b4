# CPU demo: 60 views per scene (at 256x128: the size the demo's 2D models are trained at, pc2d/demo).
counts: {car: 24, conic: 24, top: 6, bottom: 6}
batch_size: 6
occlusion: mesh
# Beyond the paper: fine-tuning keeps the pseudo-labels that lead class 0 (buildings, poles) by the most, not
# those of the largest share: the selected car labels go from 31 % to 46 % car, the vegetation labels from
# 18 % to 48 % vegetation (the rest: target buildings). Fine-tuned mIoU over fine-tuning seeds 0-3:
# 20.4 / 22.1 / 24.1 / 23.0 (mean 22.4) -> 25.5 / 22.1 / 24.4 / 24.1 (mean 24.0).
confidence: background_lead
# Beyond the paper (MMods votes with every modality): the depth member is left out of the vote. Chosen on the
# validation sequence 10 of world seeds 0-2 (pseudo-labels of 10 scored against its labels): the depth member
# alone scores 13.7 / 13.1 / 11.3 mIoU there and calls most cars truck and most sidewalk road; the vote of all
# three 22.5 / 14.6 / 14.8, of intensity and normals 26.8 / 16.2 / 18.1 (benchmarks/fusion_settings.py).
modalities: [intensity, normals]
