"""Named split presets: the paper's splits (docs/paper-fidelity.md, "Data and scenes") and the datasets' official ones.

- ``semantickitti``: the paper trains on 00-07 and 09, validates on 10 and tests on 08; ``official_*`` is
  semantic-kitti-api's split (train 00-07, 09, 10 / valid 08 / test 11-21).
- ``nuscenes``: the paper's split takes the first 630 official train scenes for training, the last 70 for
  validation and the official val scenes as its test set; the official and mini splits come from the devkit.
- ``synlidar``: the 13 sequences of the sub-sampled release; 05 and 10 are held out for validation.
"""

from __future__ import annotations

from pc2d.errors import ConfigError


def _seqs(*ids: int) -> list[str]:
    return [f"{i:02d}" for i in ids]


_STATIC: dict[str, dict[str, list[str]]] = {
    "semantickitti": {
        "train": _seqs(0, 1, 2, 3, 4, 5, 6, 7, 9),
        "val": _seqs(10),
        "test": _seqs(8),
        "official_train": _seqs(0, 1, 2, 3, 4, 5, 6, 7, 9, 10),
        "official_val": _seqs(8),
        "official_test": _seqs(*range(11, 22)),
    },
    "synlidar": {
        "train": _seqs(0, 1, 2, 3, 4, 6, 7, 8, 9, 11, 12),
        "val": _seqs(5, 10),
    },
}


def _nuscenes() -> dict[str, list[str]]:
    from nuscenes.utils.splits import create_splits_scenes

    official = create_splits_scenes()
    return {
        "train": official["train"][:630],
        "val": official["train"][630:],
        "test": list(official["val"]),
        "official_train": list(official["train"]),
        "official_val": list(official["val"]),
        "mini_train": list(official["mini_train"]),
        "mini_val": list(official["mini_val"]),
    }


_TABLES = {**{name: (lambda t=table: {k: list(v) for k, v in t.items()}) for name, table in _STATIC.items()},
           "nuscenes": _nuscenes}


def splits(dataset: str) -> dict[str, list[str]]:
    """All named splits of a dataset: split name -> sequence ids (SemanticKITTI, SynLiDAR) or scene names."""
    if dataset not in _TABLES:
        raise ConfigError(f"no named splits for {dataset!r} (a scan folder has none: use split all, every scan); "
                          f"datasets with named splits: {', '.join(_TABLES)}")
    return _TABLES[dataset]()


def get_split(dataset: str, split: str) -> list[str]:
    """The sequences or scenes of one named split (``train``, ``val``, ``test``, ``official_*``, ``mini_*``)."""
    table = splits(dataset)
    if split not in table:
        raise ConfigError(f"unknown {dataset} split {split!r}; known: {', '.join(table)}")
    return table[split]
