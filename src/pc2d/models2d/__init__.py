"""2D segmentation models (transformers SegFormer / Mask2Former), training, inference, ensembles."""
