"""Readers and writers of native LiDAR dataset formats (SemanticKITTI, nuScenes, SynLiDAR).

- ``semantickitti``: ``.bin``/``.label``/``poses.txt``/``calib.txt``/``times.txt`` and ``Sequence``;
  prediction trees ``<pred>/sequences/XX/predictions/NNNNNN.label``.
- ``synlidar``: the same files, poses already in the LiDAR frame.
- ``folder``: a user's own recording, a folder of ``.bin``/``.pcd``/``.ply``/``.las``/``.laz`` scans, optional
  poses (KITTI or TUM rows; ``poses`` estimates them with KISS-ICP), no labels; predictions written back in
  the same file type.
- ``nuscenes``: ``NuScenesReader`` (the devkit; the synthetic world writes the format: ``sim.nuscenes_writer``);
  prediction trees ``<pred>/lidarseg/<split>/<token>_lidarseg.bin``.
- ``mapillary``: Mapillary Vistas v1.2 camera images and masks (the rare-class experiment's camera data).
- ``splits``: the paper's and the official splits as named presets.
- ``evaluate``: per-split confusion matrices from native ground truth and predictions.
"""

from types import ModuleType

SEQUENCE_FORMATS = ("semantickitti", "synlidar", "folder")


def sequence_module(dataset: str) -> ModuleType:
    """The reader module of a format organised in sequences: it has ``Sequence(root, seq)`` and
    ``sequence_names(root)``, so that the stages open SemanticKITTI, SynLiDAR and scan folders alike."""
    import importlib

    from pc2d.errors import ConfigError

    if dataset not in SEQUENCE_FORMATS:
        raise ConfigError(f"{dataset!r} is not organised in sequences ({', '.join(SEQUENCE_FORMATS)} are)")
    return importlib.import_module(f"pc2d.datasets.{dataset}")
