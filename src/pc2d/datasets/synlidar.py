"""SynLiDAR native format: the SemanticKITTI layout without calib.txt, with LiDAR-frame poses.

SynLiDAR ships without poses; the paper's authors published KISS-ICP poses (``SynLiDAR_with_poses``,
``synlidar_poses/sequences/XX/poses.txt``) which are copied into each sequence folder. They are LiDAR poses
already, so no ``Tr`` conjugation is applied and no ``calib.txt`` is needed.
"""

from __future__ import annotations

from pathlib import Path

from pc2d.datasets import semantickitti
from pc2d.datasets.semantickitti import (  # the same file formats, re-exported
    prediction_path,
    read_labels,
    read_points,
    read_poses,
    sequence_names,
    write_labels,
    write_points,
    write_poses,
    write_prediction,
    write_times,
)

__all__ = ["Sequence", "prediction_path", "read_labels", "read_points", "read_poses", "sequence_names", "write_labels",
           "write_points", "write_poses", "write_prediction", "write_times"]


class Sequence(semantickitti.Sequence):
    """A SynLiDAR sequence: SemanticKITTI files, poses used as they are."""

    def __init__(self, root: str | Path, seq: str, lidar_frame_poses: bool = True):
        super().__init__(root, seq, lidar_frame_poses=lidar_frame_poses)
