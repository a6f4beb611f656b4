# The paper's inference (§4.2): 250 views per pose family (1000 per scene and modality), 1024x512,
# depth range [1, 30] m, occlusion test against a mesh depth map with delta = 0.5 m, argmax of summed scores.
counts: {car: 250, conic: 250, top: 250, bottom: 250}
placement: {width: 1024, height: 512}
near: 1.0
far: 30.0
delta: 0.5
occlusion: mesh
label_from: scores
# The authors' mmseg inference: renders upscaled 2x (1024x512 -> 2048x1024) and the scores resized back;
# Mask2Former's semantic scores summed as mmseg returns them (docs/paper-fidelity.md, "Fusion").
infer_scale: 2.0
mask_scores: mmseg
