"""pc2d: multi-view projection for unsupervised domain adaptation in LiDAR semantic segmentation.

The pipeline, one package per stage: ``sim`` (synthetic world) -> ``datasets`` (native formats) -> ``scenes``
(registered scenes) -> ``views`` + ``render`` -> ``pc2d_datasets`` (rendered 2D training sets) -> ``models2d``
(2D ensemble) -> ``fusion`` (pseudo-labels) -> ``models3d`` (MinkUNet) -> ``metrics`` / ``report``; ``pipeline``
chains them (``pc2d demo``, ``pc2d run``).
"""

__version__ = "0.1.0"
