"""Rare classes with 2D labels only (paper §4.6): PC2D pre-training on the source's 3D labels, then fine-tuning
on 2D-labelled camera images with the first backbone stage frozen, compared with a camera-only 2D model.

``config`` (``RareConfig``; its 2D runs are models2d ``Train2DConfig`` keys), ``camera_data`` (camera images +
masks as a Dataset; Mapillary Vistas is read by ``pc2d.datasets.mapillary``), ``experiment`` (``run_rare``: the
stages of both arms on the pipeline's runner; the 2D runs use the models2d trainer and ``models2d.transfer``),
``seeds`` (``run_rare_seeds``: one run per world seed, mean ± std per arm).
"""
