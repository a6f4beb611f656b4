"""Scene preparation: registration of scans into dense scenes, cropping, intensity equalisation, normals.

Public API: ``prepare_dataset(PrepareConfig)``, ``voxel_downsample``, ``Scene`` / ``write_scene`` / ``is_complete``
(the folder format, ``scene.py``). Heavy modules load lazily.
"""

from pc2d.scenes.geometry import voxel_downsample
from pc2d.scenes.scene import Scene, is_complete, write_scene


def prepare_dataset(cfg, progress: bool = True):  # type: ignore[no-untyped-def]
    """Prepare every selected scene of ``cfg`` (see ``pc2d.scenes.prepare.prepare_dataset``)."""
    from pc2d.scenes.prepare import prepare_dataset as run

    return run(cfg, progress)


__all__ = ["Scene", "is_complete", "prepare_dataset", "voxel_downsample", "write_scene"]
