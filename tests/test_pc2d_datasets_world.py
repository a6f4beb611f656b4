"""PC2D views of the synthetic world's prepared scenes (SemanticKITTI and nuScenes formats): every camera
family sees mostly scene points, and car views look along the road whichever axis the LiDAR frame calls forward."""

from pathlib import Path

import numpy as np
import pytest

from pc2d.config import load_config
from pc2d.pc2d_datasets import PC2DConfig, PC2DDataset
from pc2d.scenes.config import PrepareConfig
from pc2d.scenes.prepare import prepare_dataset
from pc2d.views.placement import FAMILIES


def first_scene(dataset: str, root: Path, out: Path) -> Path:
    cfg = load_config(PrepareConfig, ["tiny", {"dataset": dataset, "root": str(root), "out": str(out)}],
                      group="scenes")
    if dataset == "semantickitti":
        cfg.sequences, cfg.scans_per_scene = ["00"], 12  # the whole tiny sequence as one scene
    return prepare_dataset(cfg, progress=False)[0]


@pytest.mark.parametrize("dataset, fixture", [("semantickitti", "sk_tiny"), ("nuscenes", "ns_tiny")])
def test_every_family_sees_mostly_world_points(dataset: str, fixture: str, request, tmp_path: Path) -> None:
    scene = first_scene(dataset, request.getfixturevalue(fixture), tmp_path)
    cfg = load_config(PC2DConfig, [{"views": {"width": 96, "height": 48, "counts": {f: 3 for f in FAMILIES}}}])
    ds = PC2DDataset([scene], "intensity", "common10", cfg)
    cover: dict[str, list[float]] = {f: [] for f in FAMILIES}
    road: list[float] = []
    for i in range(len(ds)):
        item = ds[i]
        cover[item["family"]].append(float((item["image"].amax(0) > 0).float().mean()))
        if item["family"] == "car":
            road.append(float((item["label"][-12:] == 7).float().mean()))  # bottom rows: drivable surface
    assert all(min(c) > 0.4 and np.mean(c) > 0.5 for c in cover.values()), cover
    assert np.mean(road) > 0.5, road
