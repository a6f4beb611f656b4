# The authors' setting (official-facts §5): Mask2Former with a Swin backbone in mmseg, 1024x512 crops, batch 8,
# AdamW lr 1e-4 / wd 0.05, poly(0.9) by iteration, backbone lr x0.1, grad clip 0.01, 90k iterations as in
# their configs (the paper says 70k: iterations=70000). GPU work: run it under torchrun, e.g.
#   torchrun --nproc-per-node 2 -m pc2d.cli train-2d --preset paper batch_size=4 ...  (2 x 4 = 8)
# The Swin size behind the paper's numbers is unknown; large fits the authors' large-GPU runs.
# Weights as the authors': the Swin backbone from ImageNet (Swin-L: IN-22k at 384), the pixel decoder and the
# transformer decoder from scratch. `backbone_pretrained` takes the transformers checkpoint of the backbone (a
# hub id, a save_pretrained folder or a state-dict file; for Swin-T/S use model.name=mask2former-swin-tiny and
# microsoft/swin-tiny-patch4-window7-224). The alternative of a whole Cityscapes-trained Mask2Former is the
# extra preset `paper_cityscapes` (presets [paper, paper_cityscapes]). See docs/paper-fidelity.md.
model:
  name: mask2former-swin-large
  pretrained: null
  backbone_pretrained: microsoft/swin-large-patch4-window12-384-in22k
optim:
  lr: 1.0e-4
  weight_decay: 0.05
  backbone_lr_mult: 0.1
  poly_power: 0.9
  grad_clip: 0.01
augment:
  crop_height: 512
  crop_width: 1024
  scale_min: 0.5
  scale_max: 2.0
data:
  pc2d_preset: paper
  num_workers: 8
  val_views: 500
batch_size: 8
iterations: 90000
checkpoint_every: 5000
val_every: 10000
log_every: 50
amp: auto
