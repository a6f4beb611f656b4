# The paper's inference (§4.2): 250 views per pose family (1000 per scene and modality), 1024x512,
# depth range [1, 30] m, occlusion test against a mesh depth map with delta = 0.5 m, argmax of summed scores.
counts: {car: 250, conic: 250, top: 250, bottom: 250}
placement: {width: 1024, height: 512}
near: 1.0
far: 30.0
delta: 0.5
occlusion: mesh
# Surfels on 5 cm voxels (the presets' default 10 cm): against ray-cast truth on the demo's target world
# (benchmarks/occlusion.py), recall of visible points 97.3 against 96.7 % (64.0 / 56.1 with the movers' trails),
# precision 83.0 against 83.5 % (78.2 / 77.5), about the same time per view; the paper's NKSR mesh is not
# available (CUDA only).
mesh_voxel: 0.05
label_from: scores
# The authors' mmseg inference: renders upscaled 2x (1024x512 -> 2048x1024) and the scores resized back;
# Mask2Former's semantic scores summed as mmseg returns them (docs/paper-fidelity.md, "Fusion").
infer_scale: 2.0
mask_scores: mmseg
