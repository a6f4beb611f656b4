# Beyond the paper, on top of `paper` (presets [paper, paper_cityscapes]): start from a whole Mask2Former-Swin-L
# trained on Cityscapes (transformers checkpoint; the class head is re-initialised for the taxonomy) instead of
# the authors' ImageNet backbone with decoders from scratch. Camera-image decoders may or may not help on
# renders: an option to compare, not the paper's setting.
model:
  name: mask2former-swin-large
  pretrained: facebook/mask2former-swin-large-cityscapes-semantic
  backbone_pretrained: null
