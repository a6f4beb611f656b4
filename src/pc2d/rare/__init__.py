"""Rare classes with 2D labels only (paper §4.6): PC2D pre-training on the source's 3D labels, then fine-tuning
on 2D-labelled camera images with the first backbone stage frozen, compared with a camera-only 2D model.

``camera_data`` (camera images + masks as a Dataset), ``mapillary`` (Mapillary Vistas v1.2 reader and mapping),
``finetune`` (the training loop with a frozen first stage), ``experiment`` (``run_rare``: both arms end to end).
"""
