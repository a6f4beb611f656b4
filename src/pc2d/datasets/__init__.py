"""Readers and writers of native LiDAR dataset formats (SemanticKITTI, nuScenes, SynLiDAR).

- ``semantickitti``: ``.bin``/``.label``/``poses.txt``/``calib.txt``/``times.txt`` and ``Sequence``;
  prediction trees ``<pred>/sequences/XX/predictions/NNNNNN.label``.
- ``synlidar``: the same files, poses already in the LiDAR frame.
- ``nuscenes``: ``write_nuscenes`` (a devkit-loadable dataset with lidarseg) and ``NuScenesReader``;
  prediction trees ``<pred>/lidarseg/<split>/<token>_lidarseg.bin``.
- ``splits``: the paper's and the official splits as named presets.
- ``evaluate``: per-split confusion matrices from native ground truth and predictions.
"""
