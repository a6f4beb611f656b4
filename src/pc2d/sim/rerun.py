"""Honest re-runs of ``pc2d simulate``: a root holds one simulation, recorded in ``pc2d_simulation.json``.

The record is written before any data, so a killed run is resumed only by the same config. SemanticKITTI and
SynLiDAR roots may gain sequences (each is a function of the seed and its name alone); any other change
(seed, sizes, sensor, style) is refused, or with ``force`` the previous simulation is removed first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pc2d.config import to_dict
from pc2d.errors import DataError
from pc2d.io import write_json
from pc2d.rerun import check_fingerprint, read_record
from pc2d.sim.config import SimConfig

RECORD = "pc2d_simulation.json"
# what `pc2d simulate` writes in a root, by format (removed by --force)
OUTPUTS = {"semantickitti": ["sequences", RECORD], "synlidar": ["sequences", RECORD],
           "nuscenes": ["v1.0-mini", "samples", "sweeps", "lidarseg", "maps", "pc2d_camera_masks", RECORD]}


def fingerprint(cfg: SimConfig) -> dict[str, Any]:
    """The config, less the sequence list where sequences are independent folders."""
    fp = to_dict(cfg)
    if cfg.format != "nuscenes":
        fp.pop("sequences")
    return fp


def claim_root(cfg: SimConfig, out: Path, force: bool) -> None:
    """Refuse a root simulated with another config (``force``: remove that simulation); record this one.

    A folder that holds a dataset but no record (a real dataset, say) is never written into, even with force.
    """
    foreign = [out / name for name in OUTPUTS[cfg.format] if name != RECORD and (out / name).exists()]
    if foreign and not (out / RECORD).exists():
        raise DataError(foreign[0], "exists, but this folder was not written by `pc2d simulate` (no "
                                    f"{RECORD}); choose another --out")
    check_fingerprint(out / RECORD, fingerprint(cfg), force, [out / name for name in OUTPUTS[cfg.format]],
                      "a simulated dataset")
    config = to_dict(cfg)
    previous = (read_record(out / RECORD) or {}).get("config", {}).get("sequences", [])
    if cfg.format != "nuscenes":
        config["sequences"] = [*previous, *(s for s in cfg.sequences if s not in previous)]
    write_json(out / RECORD, {"generator": "pc2d.sim", "fingerprint": fingerprint(cfg), "config": config})
