"""pc2d: multi-view projection for unsupervised domain adaptation in LiDAR semantic segmentation.

The pipeline, one package per stage: ``sim`` (synthetic world) -> ``datasets`` (native formats) -> ``scenes``
(registered scenes) -> ``views`` + ``render`` -> ``pc2d_datasets`` (rendered 2D training sets) -> ``models2d``
(2D ensemble) -> ``fusion`` (pseudo-labels) -> ``models3d`` (MinkUNet) -> ``metrics`` / ``report``; ``pipeline``
chains them (``pc2d demo``, ``pc2d run``).
"""

import os

# OpenMP worker threads that spin while they wait make multi-threaded torch 10-40x slower as soon as another
# process shares the cores (measured on 2 cores: a 2M-point render went from 30 ms to 1 s); passive waiting costs
# next to nothing on idle cores. Only a default: set OMP_WAIT_POLICY yourself to override. Must precede torch.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
